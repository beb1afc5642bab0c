# DAgger for a tracking student: distillation's settings with the tracking networks' shape
# (ppo_tracking's [512, 256, 128]), so that algo=ppo_bc_tracking can fine-tune the same network.
defaults:
  - distillation
  - _self_
actor_hidden_dims: [512, 256, 128]
critic_hidden_dims: [512, 256, 128]
