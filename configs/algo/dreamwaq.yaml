# DreamWaq (Nahrendra et al. 2023): rsl-rl-lib PPO (the ppo defaults) plus a β-VAE context
# estimator over the policy's observation history (legged_rl/models/dreamwaq.py,
# legged_rl/algos/dreamwaq.py). Encoder [128, 64] -> v̂ (3) + z (16); decoder [64, 128] -> o_{t+1}.
defaults:
  - ppo
  - _self_

name: dreamwaq
estimator:
  latent_dim: 16
  encoder_hidden_dims: [128, 64]
  decoder_hidden_dims: [64, 128]
  velocity_loss_weight: 1.0
  reconstruction_loss_weight: 1.0
  kl_weight: 0.1
  learning_rate: 1.0e-3
