defaults:
  - tracking_g1
  - _self_

# DeepMimic's walk (MIT), retargeted to the G1 with legged-rl retarget, 8 cycles.
name: tracking_g1_walk
entry_point: tasks.tracking.tracking:TrackingTask
description: "G1 tracks DeepMimic's walk (MIT), retargeted to the G1 with legged-rl retarget, 8 cycles"
motion:
  clip: assets/motions/g1/deepmimic_walk.npz
