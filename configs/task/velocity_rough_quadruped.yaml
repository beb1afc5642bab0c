defaults:
  - velocity_schema
  - velocity_flat_quadruped
  - override /terrain@_global_.terrain: rough
  # The rough recipe keeps PPO's [128, 128, 128] networks (the height scan widens the critic's input).
  - override /algo@_global_.algo: ppo
  - _self_

# The flat quadruped task on the rough tile grid (rough ground, slopes, stairs, blocks) with the
# game-style terrain curriculum; the critic also sees a height scan around the base.
name: velocity_rough_quadruped
entry_point: tasks.locomotion.velocity:VelocityTask
description: Go1-class quadruped tracks velocity commands over rough ground, slopes, stairs and blocks (curriculum)
observations:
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
      - {name: friction_scale, scale: 1.0}
      - {name: added_mass, scale: 1.0}
      - {name: motor_strength, scale: 1.0}
      - {name: height_scan, scale: 1.0, clip: 1.0}
  # A CNN would read the same scan as a 2-D group, (N, 1, 17, 11) as rsl-rl's CNNModel takes it:
  # height_map: {terms: [{name: height_scan, clip: 1.0}], shape: [1, 17, 11]}
height_scan:
  offset_m: 0.3
