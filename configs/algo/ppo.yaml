# rsl-rl-lib PPO, legged_gym lineage defaults scaled to a few hundred envs on 2 cores.
name: ppo
num_steps_per_env: 24
save_interval: 50
actor_hidden_dims: [128, 128, 128]
critic_hidden_dims: [128, 128, 128]
activation: elu
init_noise_std: 1.0
obs_normalization: true
learning_rate: 1.0e-3
num_learning_epochs: 5
num_mini_batches: 4
clip_param: 0.2
gamma: 0.99
lam: 0.95
value_loss_coef: 1.0
entropy_coef: 0.01
max_grad_norm: 1.0
schedule: adaptive
desired_kl: 0.01
# bfloat16 autocast in the update (config.py, AlgoConfig.mixed_precision): off by default.
mixed_precision: false
