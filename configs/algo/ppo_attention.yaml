# PPO whose actor encodes the elevation map by attention (He et al., Science Robotics 2025;
# legged_rl/models/attention_map.py): a 3 x 3 CNN makes one token per map point beside the point's
# x, y and height, a proprioception embedding queries them with 64-dim, 16-head attention, and the
# policy head reads the attended feature beside proprioception. The critic: PPO's MLP.
defaults:
  - ppo
  - _self_
name: ppo_attention
embed_dim: 64
num_heads: 16
cnn_channels: [16]
query_hidden_dims: [128]
