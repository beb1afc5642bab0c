defaults:
  - velocity_schema
  - velocity_rough_quadruped
  - _self_

# The teacher of teacher-student: PPO whose policy also reads privileged state (true base velocity,
# foot contacts, the height scan around the base). Not deployable: it is distilled into
# velocity_rough_quadruped_student, which sees only the proprioceptive history.
name: velocity_rough_quadruped_teacher
entry_point: tasks.locomotion.velocity:VelocityTask
description: Privileged teacher - rough-terrain quadruped whose policy sees base velocity, contacts and a height scan
privileged_policy: true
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
      - {name: base_lin_vel, scale: 2.0}
      - {name: foot_contact, scale: 1.0}
      - {name: height_scan, scale: 1.0, clip: 1.0}
