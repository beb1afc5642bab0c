# PPO with [64, 64] actor and critic, for the 8-joint TinyQuad (the CI and quickstart task): its env
# is so cheap that the update of the [128, 128, 128] pair was half of an iteration. In 150
# iterations x 512 envs it learns as far as the larger pair (docs/benchmarks.md, issue 22).
defaults:
  - ppo
  - _self_
actor_hidden_dims: [64, 64]
critic_hidden_dims: [64, 64]
