# PPO with an MLP actor of about the attention map encoder's size (81 k parameters on
# mlp_map_quadruped's 279 inputs, against ppo_attention's 80.8 k): the baseline of issue 25.
defaults:
  - ppo
  - _self_
actor_hidden_dims: [176, 128, 64]
