defaults:
  - tracking_schema
  - override /robot@_global_.robot: g1_track
  - override /algo@_global_.algo: ppo_tracking

# BeyondMimic-style motion tracking on the full 29-joint G1: give any clip by path,
# e.g. `legged-rl train task=tracking_g1 task.motion.clip=g1/g1_moves/bonus/B_HandsUp.csv`.
# Rewards, sigmas and terminations follow BeyondMimic (arXiv 2508.08241; ../shared/ALGORITHMS.md).
name: tracking_g1
description: Unitree G1 (29 joints) tracks one reference motion clip (BeyondMimic-style)
entry_point: tasks.tracking.tracking:TrackingTask
episode_length_s: 10.0
motion:
  # The default clip: DeepMimic's walk retargeted to the G1 (assets/motions/g1/, MIT).
  clip: assets/motions/g1/deepmimic_walk.npz
  anchor_body: torso_link
  # BeyondMimic's 14 tracked bodies of the G1 and its 4 end effectors.
  body_names: [pelvis, left_hip_roll_link, left_knee_link, left_ankle_roll_link,
               right_hip_roll_link, right_knee_link, right_ankle_roll_link, torso_link,
               left_shoulder_roll_link, left_elbow_link, left_wrist_yaw_link,
               right_shoulder_roll_link, right_elbow_link, right_wrist_yaw_link]
  end_effector_bodies: [left_ankle_roll_link, right_ankle_roll_link, left_wrist_yaw_link, right_wrist_yaw_link]
observations:
  policy:
    noise: true
    terms:
      - {name: motion_command, scale: 1.0}
      - {name: motion_anchor_ori_b, scale: 1.0}
      - {name: base_ang_vel, scale: 1.0, noise: 0.2}
      - {name: joint_pos_rel, scale: 1.0, noise: 0.01}
      - {name: joint_vel, scale: 1.0, noise: 0.5}
      - {name: last_action, scale: 1.0}
  critic:
    terms:
      - {name: motion_command, scale: 1.0}
      - {name: motion_anchor_pos_b, scale: 1.0}
      - {name: motion_anchor_ori_b, scale: 1.0}
      - {name: robot_body_pos_b, scale: 1.0}
      - {name: robot_body_ori_b, scale: 1.0}
      - {name: base_lin_vel, scale: 1.0}
      - {name: base_ang_vel, scale: 1.0}
      - {name: joint_pos_rel, scale: 1.0}
      - {name: joint_vel, scale: 1.0}
      - {name: last_action, scale: 1.0}
# Registered terms (legged_rl/terms/registry.py): rewards are `name: weight` or
# `name: {weight: W, params: {...}}`; any termination that fires ends the episode (time-outs don't).
terminations:  # BeyondMimic's tracking failures, at the task's *_limit knobs (TrackingTaskConfig)
  anchor_height_error: {}
  anchor_ori_error: {}
  end_effector_height_error: {}
rewards:
  motion_anchor_pos: 0.5
  motion_anchor_ori: 0.5
  motion_body_pos: 1.0
  motion_body_ori: 1.0
  motion_body_lin_vel: 1.0
  motion_body_ang_vel: 1.0
  action_rate: -0.1
  joint_limits: -10.0
# The sim2sim target (Menagerie's G1) has no passive joint damping and armature 0.01 on every
# joint, where the training scene has damping up to 2 and armature 0.0036-0.025 per motor:
# randomise both over ranges that cover the target.
randomization:
  friction: [0.3, 1.6]
  base_com_offset_m: 0.025
  joint_damping_scale: [0.0, 1.5]
  armature_scale: [0.4, 2.8]
  push_interval_s: 2.0
  push_vel_xy_mps: 0.5
