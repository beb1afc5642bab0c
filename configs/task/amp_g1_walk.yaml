defaults:
  - amp_schema
  - override /robot@_global_.robot: g1_fb
  - override /algo@_global_.algo: amp

# The 29-joint G1 walks to joystick commands in the style of DeepMimic's walk retargeted to it (AMP):
# tracking terms and a few safety penalties, no gait-shaping terms (no stride clock, contact
# schedule, foot clearance or posture): the discriminator's style reward stands in for them, and the
# arms swing as in the clip instead of being welded.
name: amp_g1_walk
description: Unitree G1 (29 joints) walks to velocity commands in the style of a walk clip (AMP)
entry_point: tasks.amp.amp_task:AMPTask
episode_length_s: 20.0
# Commands stay where the data is: the one walk clip goes forward at 0.7 m/s, turning gently (yaw
# rate std 0.43 rad/s), never backward, sideways or standing. Wider ranges (-0.5..1 m/s, +-0.3 m/s
# sideways, +-1 rad/s, 10 % standing) left the discriminator at 0.999 accuracy from iteration ~90 and
# the style reward at 0.03 (session 13, 700 iterations): states the clip never shows are easy to tell.
commands:
  lin_vel_x: [0.0, 1.0]
  lin_vel_y: [-0.2, 0.2]
  ang_vel_yaw: [-0.5, 0.5]
  resample_s: 5.0
  standing_fraction: 0.0
amp_clips:
  - assets/motions/g1/deepmimic_walk.npz
key_bodies: [left_ankle_roll_link, right_ankle_roll_link, left_wrist_yaw_link, right_wrist_yaw_link]
# Half the episodes start at a random frame of the clip (reference-state initialisation, AMP's own
# choice): from the default pose alone, 140 iterations had episodes of ~1.2 s (session 13).
reset_from_clips: 0.5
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
  # What the discriminator reads as (s, s'): AMP's features (Peng et al. 2021), the same terms on the
  # env and on every clip frame (tasks/amp/expert.py). Noise-free; the discriminator standardises.
  amp:
    history_length: 2
    terms:
      - {name: base_height}
      - {name: base_tangent_normal}
      - {name: base_lin_vel}
      - {name: base_ang_vel}
      - {name: joint_pos_rel}
      - {name: joint_vel}
      - {name: key_body_pos_b}
terminations:
  fall: {}  # pelvis below 0.45 m or tilted past 1 rad (robot g1_fb)
# Per step the sum must stay positive while the policy still flails, or ending an episode early is
# what pays: 29 joints of action noise cost ~0.06 per step at action_rate -0.05 (session 13), so
# regularisers are light and an alive bonus keeps living worth it; the style reward does the rest.
rewards:
  track_lin_vel_xy: 1.0
  track_lin_vel_xy_fine: {term: track_lin_vel_xy, weight: 1.0, params: {sigma: 0.1}}
  track_ang_vel_z: 0.5
  track_ang_vel_z_fine: {term: track_ang_vel_z, weight: 0.5, params: {sigma: 0.1}}
  alive: 0.5
  lin_vel_z: -0.5
  ang_vel_xy: -0.05
  action_rate: -0.005
  joint_limits: -1.0
  termination: -10.0
tracking_sigma: 0.25
randomization:
  friction: [0.3, 1.2]
  added_base_mass_kg: [-1.0, 3.0]
  base_com_offset_m: 0.02
  joint_damping_scale: [0.0, 1.5]
  armature_scale: [0.4, 2.8]
  action_latency_steps: [0, 1]
  push_interval_s: 10.0
  push_vel_xy_mps: 0.5
