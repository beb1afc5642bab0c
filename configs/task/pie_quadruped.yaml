defaults:
  - velocity_schema
  - attention_quadruped
  - override /terrain@_global_.terrain: parkour
  - override /algo@_global_.algo: ppo_pie
  - _self_

# Issue 25's PIE on the quadruped: the attention task's commands, rewards, terminations, map and
# privileged critic, on gaps, hurdles and high steps (configs/terrain/parkour.yaml). The policy group
# is the attention task's (proprioception, then the noisy map and its mask), one frame: the GRU
# keeps the history. PIE's targets: the true base velocity (explicit estimate, scored by the
# evaluator) and the noise-free map (what the latent decodes).
name: pie_quadruped
description: Go1-class quadruped crosses gaps, hurdles and high steps with PIE's map encoder, GRU and estimates (Luo et al. 2024)
entry_point: tasks.locomotion.velocity:VelocityTask
observations:
  estimator_target:
    terms:
      - {name: base_lin_vel, scale: 1.0}
  map_target:
    terms:
      - {name: height_map, scale: 1.0, clip: 1.0}
