# PPO for flat-ground velocity tracking: legged_gym's flat-terrain networks ([128, 64, 32] actor
# and critic, its ANYmal-C flat recipe) instead of [128, 128, 128]. On 2 cores the update is about
# half of an iteration with the larger pair; this pair halves the update (docs/benchmarks.md, issue 22).
defaults:
  - ppo
  - _self_
actor_hidden_dims: [128, 64, 32]
critic_hidden_dims: [128, 64, 32]
