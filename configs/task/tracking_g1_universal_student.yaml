defaults:
  - tracking_g1_universal
  - override /algo@_global_.algo: distillation_tracking
  - _self_

# The deployable student of the universal tracker (issue 24): the reference window and
# proprioception only (no base linear velocity, no world positions), 5 frames of it, trained by
# DAgger against a tracking_g1_universal_teacher run, then fine-tuned by PPO next to the teacher:
#   legged-rl train task=tracking_g1_universal_student teacher_run=<teacher run>
#   legged-rl train task=tracking_g1_universal_student algo=ppo_bc_tracking \
#       teacher_run=<teacher run> init_from=<student run>
name: tracking_g1_universal_student
entry_point: tasks.tracking.universal:UniversalTrackingTask
description: "Deployable student - the universal G1 tracker on a 5-frame history of window and proprioception, distilled from the privileged teacher"
observations:
  policy:
    history_length: 5
