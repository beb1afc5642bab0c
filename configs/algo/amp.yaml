# AMP (legged_rl/algos/amp): PPO ([128, 64, 32] networks, as ppo_flat) plus a discriminator on
# (s, s') whose least-squares score pays a style reward next to the task's. Discriminator sizes for
# a 2-core CPU: the papers' [1024, 512] with 4096-sample batches would cost ~10 s per iteration here.
defaults:
  - ppo
  - _self_
name: amp
actor_hidden_dims: [128, 64, 32]
critic_hidden_dims: [128, 64, 32]
task_weight: 1.0
style_weight: 2.0
discriminator:
  hidden_dims: [512, 256]
  learning_rate: 1.0e-4
  weight_decay: 5.0e-4
  logit_regularization: 0.05
  gradient_penalty: 10.0
  batch_size: 1024
  steps_per_update: 0
  replay_size: 200000
