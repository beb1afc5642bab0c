# PPO fine-tuning of a distilled tracking student (ppo_bc with ppo_tracking's networks and entropy).
defaults:
  - ppo_bc
  - _self_
actor_hidden_dims: [512, 256, 128]
critic_hidden_dims: [512, 256, 128]
entropy_coef: 0.005
