defaults:
  - velocity_schema
  - velocity_flat_g1_legs
  - override /terrain@_global_.terrain: stairs
  - _self_

# The flat G1 recipe on the stairs-weighted tile grid, blind: the policy and the critic read the same
# terms as velocity_flat_g1_legs, so a flat run's weights start it (`init_from=<flat run>`), and the
# swing foot is asked to clear 12 cm instead of 8 (a blind robot must lift its feet for a step it
# cannot see).
name: velocity_rough_g1_legs
description: Unitree G1, policy on the 12 leg joints, blind, walks to velocity commands over stairs and rough ground (curriculum)
entry_point: tasks.locomotion.velocity:VelocityTask
foot_clearance_target_m: 0.12
