defaults:
  - velocity_schema
  - attention_quadruped
  - override /algo@_global_.algo: ppo_map_mlp
  - _self_

# Issue 25's baseline for the attention map encoder: the same task, map and critic, the policy an
# MLP on the same flat observation (proprioception, then the map's heights and mask) with about the
# attention actor's parameter count (configs/algo/ppo_map_mlp.yaml: [176, 128, 64], 81 k against 80.8 k).
name: mlp_map_quadruped
description: Baseline - the attention task's quadruped with an MLP of equal size on the same elevation map
entry_point: tasks.locomotion.velocity:VelocityTask
