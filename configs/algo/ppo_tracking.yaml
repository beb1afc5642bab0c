# PPO for motion tracking. BeyondMimic trains [512, 256, 128] actors with 4096 envs; at a few
# hundred envs on 2 cores we keep that shape. The initial action noise is 0.5, not 1.0: with
# BeyondMimic's action-rate weight (-0.1) and 29 joints, a std of 1.0 makes the action-rate
# penalty outweigh every tracking term, so an early policy earns more by failing at once.
defaults:
  - ppo
  - _self_
actor_hidden_dims: [512, 256, 128]
critic_hidden_dims: [512, 256, 128]
init_noise_std: 0.5
entropy_coef: 0.005
