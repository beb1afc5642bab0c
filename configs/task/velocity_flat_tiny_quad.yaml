defaults:
  - velocity_schema
  - override /robot@_global_.robot: tiny_quad
  - override /algo@_global_.algo: ppo_small

# Joystick velocity tracking on flat ground for the TinyQuad; the CI and quickstart default.
name: velocity_flat_tiny_quad
description: TinyQuad (8 joints) tracks vx, vy and yaw-rate commands on flat ground
entry_point: tasks.locomotion.velocity:VelocityTask
episode_length_s: 20.0
commands:
  lin_vel_x: [-0.5, 1.0]
  lin_vel_y: [-0.3, 0.3]
  ang_vel_yaw: [-1.0, 1.0]
  resample_s: 5.0
  standing_fraction: 0.1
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
  critic:
    terms:
      - {name: base_lin_vel, scale: 2.0}
      - {name: base_ang_vel, scale: 0.25}
      - {name: projected_gravity, scale: 1.0}
      - {name: velocity_command, scale: 1.0}
      - {name: joint_pos_rel, scale: 1.0}
      - {name: joint_vel, scale: 0.05}
      - {name: last_action, scale: 1.0}
      - {name: foot_contact, scale: 1.0}
      - {name: base_height, scale: 1.0}
# Registered terms (legged_rl/terms/registry.py): rewards are `name: weight` or
# `name: {weight: W, params: {...}}`; any termination that fires ends the episode (time-outs don't).
terminations:
  fall: {}  # base below robot.min_base_height_m or tilted past robot.max_tilt_rad
rewards:
  track_lin_vel_xy: 1.5
  track_ang_vel_z: 0.75
  lin_vel_z: -2.0
  ang_vel_xy: -0.05
  flat_orientation: -2.0
  torques: -2.0e-4
  joint_acc: -2.5e-7
  action_rate: -0.01
  feet_air_time: 1.0
  termination: -10.0
tracking_sigma: 0.25
feet_air_time_target_s: 0.2
