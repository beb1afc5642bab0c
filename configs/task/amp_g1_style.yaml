defaults:
  - amp_g1_walk
  - _self_

# AMP's style reward alone: no task reward and no command (every command is zero), every episode
# from the default pose. Does the G1 move like the walk clip without being told to? (docs/amp.md)
name: amp_g1_style
entry_point: tasks.amp.amp_task:AMPTask
description: Unitree G1 (29 joints) paid only for looking like a walk clip (AMP style reward, no task)
commands:
  lin_vel_x: [0.0, 0.0]
  lin_vel_y: [0.0, 0.0]
  ang_vel_yaw: [0.0, 0.0]
  standing_fraction: 0.0
rewards: {}
reset_from_clips: 0.0
