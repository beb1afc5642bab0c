defaults:
  - tracking_g1
  - _self_

# DeepMimic's spinkick (MIT), retargeted to the G1 with legged-rl retarget.
name: tracking_g1_spinkick
entry_point: tasks.tracking.tracking:TrackingTask
description: "G1 tracks DeepMimic's spinkick (MIT), retargeted to the G1 with legged-rl retarget"
motion:
  clip: assets/motions/g1/deepmimic_spinkick.npz
