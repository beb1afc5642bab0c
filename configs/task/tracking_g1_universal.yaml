defaults:
  - tracking_g1
  - _self_

# One G1 policy for any clip (issue 24, first part): a library of clips, commanded by a window of
# the reference's next frames relative to the robot (kind `motion_window`, docs/imitation.md, "The
# universal tracker"). Training reads G1 Moves from the motion data folder (CC-BY-4.0,
# experientialtech) and the DeepMimic clips of assets/motions/g1/ (MIT).
name: tracking_g1_universal
entry_point: tasks.tracking.universal:UniversalTrackingTask
description: "G1 tracks a library of clips with one policy commanded by a reference window (G1 Moves CC-BY-4.0, DeepMimic MIT)"
motion:
  # What `legged-rl eval POLICY` plays without --motion (embedded in the export).
  clip: assets/motions/g1/deepmimic_walk.npz
  # The training library: CSVs only (the dataset's two NPZs repeat two of its CSVs).
  clips:
    - g1/g1_moves/dance/*.csv
    - g1/g1_moves/karate/*.csv
    - g1/g1_moves/bonus/*.csv
    - assets/motions/g1/*.npz
  # Held out, never trained on (removed from what `clips` matches): two dances, two karate
  # moves and one bonus clip, for `legged-rl eval POLICY --motion ...` on unseen motion.
  validation_clips:
    - g1/g1_moves/dance/J_Dance9_PeaceMaker.csv
    - g1/g1_moves/dance/B_SpiralDance.csv
    - g1/g1_moves/karate/M_Move9.csv
    - g1/g1_moves/karate/B_ChopsKarate.csv
    - g1/g1_moves/bonus/B_Fence1.csv
  window_offsets: [0, 1, 2, 5, 10, 25, 50]
observations:
  policy:
    noise: true
    terms:
      - {name: motion_window, scale: 1.0}
      - {name: base_ang_vel, scale: 1.0, noise: 0.2}
      - {name: projected_gravity, scale: 1.0, noise: 0.05}
      - {name: joint_pos_rel, scale: 1.0, noise: 0.01}
      - {name: joint_vel, scale: 1.0, noise: 0.5}
      - {name: last_action, scale: 1.0}
  critic:
    terms:
      - {name: motion_window, scale: 1.0}
      - {name: motion_window_anchor_pos_b, scale: 1.0}
      - {name: robot_body_pos_b, scale: 1.0}
      - {name: robot_body_ori_b, scale: 1.0}
      - {name: base_lin_vel, scale: 1.0}
      - {name: base_ang_vel, scale: 1.0}
      - {name: projected_gravity, scale: 1.0}
      - {name: joint_pos_rel, scale: 1.0}
      - {name: joint_vel, scale: 1.0}
      - {name: last_action, scale: 1.0}
