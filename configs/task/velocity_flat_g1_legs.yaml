defaults:
  - velocity_schema
  - override /robot@_global_.robot: g1_legs
  - override /algo@_global_.algo: ppo_flat

# Joystick walking for the G1 with the policy on the 12 leg joints (waist and arms held). A humanoid
# recipe after unitree_rl_gym's public G1 config: a 0.8 s stride clock in the observation, a
# contact-schedule reward, swing-foot height, base height, hip roll/yaw posture, and a small alive
# bonus; randomised friction, payload, motor strength, joint damping and armature so it survives
# Menagerie's full G1. Action rate -0.05 (unitree_rl_gym's -0.01 left a policy whose targets jump
# by 0.1 rad per step; mjlab uses -0.1).
name: velocity_flat_g1_legs
description: Unitree G1, policy on the 12 leg joints, walks to vx, vy and yaw-rate commands on flat ground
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
      - {name: gait_phase, scale: 1.0}
  critic:
    terms:
      - {name: base_lin_vel, scale: 2.0}
      - {name: base_ang_vel, scale: 0.25}
      - {name: projected_gravity, scale: 1.0}
      - {name: velocity_command, scale: 1.0}
      - {name: joint_pos_rel, scale: 1.0}
      - {name: joint_vel, scale: 0.05}
      - {name: last_action, scale: 1.0}
      - {name: gait_phase, scale: 1.0}
      - {name: foot_contact, scale: 1.0}
      - {name: base_height, scale: 1.0}
      - {name: friction_scale, scale: 1.0}
      - {name: added_mass, scale: 1.0}
# Registered terms (legged_rl/terms/registry.py): rewards are `name: weight` or
# `name: {weight: W, params: {...}}`; any termination that fires ends the episode (time-outs don't).
terminations:
  fall: {}  # base below robot.min_base_height_m or tilted past robot.max_tilt_rad
rewards:
  # Tracking by two kernels each: the wide one (tracking_sigma, 0.25 (m/s)^2) pays from the start,
  # the narrow one (0.1) still has a gradient at a 0.1 m/s error, where the wide one pays 0.96.
  # One stage instead of the old second stage that narrowed the kernel by hand (docs/benchmarks.md).
  track_lin_vel_xy: 1.0
  track_lin_vel_xy_fine: {term: track_lin_vel_xy, weight: 1.0, params: {sigma: 0.1}}
  track_ang_vel_z: 0.5
  track_ang_vel_z_fine: {term: track_ang_vel_z, weight: 0.5, params: {sigma: 0.1}}
  lin_vel_z: -2.0
  ang_vel_xy: -0.05
  flat_orientation: -1.0
  base_height: -10.0
  joint_acc: -2.5e-7
  action_rate: -0.05
  joint_limits: -5.0
  alive: 0.15
  joint_deviation: -1.0
  feet_slip: -0.2
  feet_clearance: -20.0
  gait_contact: 0.18
  termination: -10.0
tracking_sigma: 0.25
base_height_target_m: 0.75
foot_clearance_target_m: 0.08
gait_period_s: 0.8
deviation_joints: [left_hip_roll_joint, left_hip_yaw_joint, right_hip_roll_joint, right_hip_yaw_joint]
randomization:
  friction: [0.3, 1.2]
  added_base_mass_kg: [-1.0, 3.0]
  kp_scale: [0.9, 1.1]
  # The training scene gives the legs passive damping 2 (1 and 0.2 at the ankles) and armature
  # 0.007-0.025; Menagerie's G1 has no passive damping and armature 0.01. A policy trained on the
  # scene's values alone chatters at 25 Hz there (hip pitch targets alternating by ~2 per step).
  joint_damping_scale: [0.0, 1.5]
  armature_scale: [0.4, 1.5]
  action_latency_steps: [0, 1]
  push_interval_s: 10.0
  push_vel_xy_mps: 0.5
