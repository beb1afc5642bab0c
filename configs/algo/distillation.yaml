# Teacher-student by DAgger with rsl-rl-lib's Distillation and DistillationRunner: the student acts
# in its own envs, the frozen teacher (teacher_run=<its run folder>) labels every visited state,
# MSE on actions (Lee et al. 2020; rsl-rl's defaults: 1e-3, gradient_length 15).
defaults:
  - ppo
  - _self_

name: distillation
learning_rate: 1.0e-3
# 4 passes over each 24-step rollout, a student step every 6 env steps: 16 steps per iteration.
num_learning_epochs: 4
gradient_length: 6
loss_type: mse
# The student's own action noise while it collects: small, so it visits the states it will meet.
init_noise_std: 0.1
