defaults:
  - tracking_g1_universal
  - _self_

# The teacher of the universal tracker's teacher-student (issue 24): PPO over the same library and
# window, whose policy also reads privileged state: the true base velocity, where each window
# frame's reference anchor is relative to the robot's (a world position a robot does not have), and
# foot contacts. Each is a term the evaluator computes too, so the teacher is scored in sim2sim like
# its students. (The robot's own body poses in its anchor frame, which the critic reads, add nothing
# here: they are forward kinematics of the joint positions the policy already sees.) Not
# deployable; distilled into tracking_g1_universal_student:
#   legged-rl train task=tracking_g1_universal_student teacher_run=<this task's run folder>
name: tracking_g1_universal_teacher
entry_point: tasks.tracking.universal:UniversalTrackingTask
description: "Privileged teacher - the universal G1 tracker whose policy also sees base velocity, reference anchor offsets and contacts"
privileged_policy: true
observations:
  policy:
    noise: true
    terms:
      - {name: motion_window, scale: 1.0}
      - {name: motion_window_anchor_pos_b, scale: 1.0}
      - {name: base_lin_vel, scale: 1.0}
      - {name: foot_contact, scale: 1.0}
      - {name: base_ang_vel, scale: 1.0, noise: 0.2}
      - {name: projected_gravity, scale: 1.0, noise: 0.05}
      - {name: joint_pos_rel, scale: 1.0, noise: 0.01}
      - {name: joint_vel, scale: 1.0, noise: 0.5}
      - {name: last_action, scale: 1.0}
