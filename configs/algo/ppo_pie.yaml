# PIE (Luo et al., RA-L 2024; legged_rl/models/pie.py, legged_rl/algos/pie.py): one-stage PPO whose
# recurrent actor encodes the elevation map with a small CNN [16, 32 (stride 2)] -> 64, runs a GRU
# (128) over [proprioception, map feature], and estimates from it the base velocity (explicit) and a
# 16-d latent (implicit), decoded into the noise-free map and the next proprioceptive frame. The
# policy head reads [proprioception, velocity estimate, latent mean]. The critic: PPO's MLP.
defaults:
  - ppo
  - _self_
name: ppo_pie
gru_hidden_dim: 128
map_cnn_channels: [16, 32]
map_feature_dim: 64
map_loss_weight: 1.0
estimator:
  latent_dim: 16
  encoder_hidden_dims: [128]
  decoder_hidden_dims: [128]
  velocity_loss_weight: 1.0
  # The successor term (45 normalised, partly noise) is ~30x the velocity term: at weight 1 it took
  # the shared GRU, and the velocity estimate fell to 1/3 of a zero predictor's MSE within 50 Adam
  # steps and rose back to 2/3; at 0.1 it reached 0.08 in 300 (one 48-step rollout of 64 envs).
  reconstruction_loss_weight: 0.1
  kl_weight: 0.1
  learning_rate: 1.0e-3
