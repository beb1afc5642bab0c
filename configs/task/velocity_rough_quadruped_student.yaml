defaults:
  - velocity_schema
  - velocity_rough_quadruped
  - override /algo@_global_.algo: distillation
  - _self_

# The student of teacher-student: the blind policy (5 frames of the deployable observation, the same
# input DreamWaq gets), trained by DAgger against a velocity_rough_quadruped_teacher run:
#   legged-rl train task=velocity_rough_quadruped_student teacher_run=<teacher run folder>
name: velocity_rough_quadruped_student
entry_point: tasks.locomotion.velocity:VelocityTask
description: Blind student - rough-terrain quadruped distilled (DAgger) from the privileged teacher on a 5-frame history
observations:
  policy:
    history_length: 5
