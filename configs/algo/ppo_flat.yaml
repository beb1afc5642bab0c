# PPO for flat-ground velocity tracking: legged_gym's flat-terrain networks ([128, 64, 32] actor
# and critic, its ANYmal-C flat recipe) instead of [128, 128, 128]. On 2 cores the update was 40-50 %
# of an iteration with the larger pair; this pair makes it 1.4-1.6x cheaper (docs/benchmarks.md, issue 22).
defaults:
  - ppo
  - _self_
actor_hidden_dims: [128, 64, 32]
critic_hidden_dims: [128, 64, 32]
