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
# A config inherits its defaults' rewards (an empty mapping merges to no change), so each of
# amp_g1_walk's terms is switched off by a zero weight; tests/test_amp.py checks that none is left.
rewards:
  track_lin_vel_xy: 0.0
  track_lin_vel_xy_fine: {term: track_lin_vel_xy, weight: 0.0}
  track_ang_vel_z: 0.0
  track_ang_vel_z_fine: {term: track_ang_vel_z, weight: 0.0}
  alive: 0.0
  lin_vel_z: 0.0
  ang_vel_xy: 0.0
  action_rate: 0.0
  joint_limits: 0.0
  termination: 0.0
reset_from_clips: 0.0
