defaults:
  - tracking_g1
  - _self_

# G1 Moves karate M_Move20, 23 s (CC-BY-4.0, experientialtech; read from the motion data folder).
name: tracking_g1_karate
entry_point: tasks.tracking.tracking:TrackingTask
description: "G1 tracks G1 Moves karate M_Move20, 23 s (CC-BY-4.0, experientialtech; read from the motion data folder)"
motion:
  clip: g1/g1_moves/karate/M_Move20.csv
