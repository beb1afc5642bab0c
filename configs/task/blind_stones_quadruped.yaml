defaults:
  - velocity_schema
  - attention_quadruped
  - override /algo@_global_.algo: ppo
  - _self_

# Issue 25's blind baseline: the attention task (stepping stones, the same commands, rewards,
# terminations and privileged critic) with a policy that reads proprioception only.
name: blind_stones_quadruped
description: Baseline - the attention task's quadruped without the elevation map (proprioception only)
entry_point: tasks.locomotion.velocity:VelocityTask
observations:
  policy:
    noise: true
    terms:
      - {name: base_ang_vel, scale: 0.25, noise: 0.2}
      - {name: projected_gravity, scale: 1.0, noise: 0.05}
      - {name: velocity_command, scale: 1.0}
      - {name: joint_pos_rel, scale: 1.0, noise: 0.01}
      - {name: joint_vel, scale: 0.05, noise: 1.5}
      - {name: last_action, scale: 1.0}
