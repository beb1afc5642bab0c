# Forward-backward representations (legged_rl/algos/fb), reward-free and off-policy, sized for the
# 12-joint quadruped (fb_quadruped) on a 2-core CPU, where gradient updates, not env steps, are the
# cost (~0.1 s per update of these sizes on one core against ~10k env steps/s): smaller networks
# than Meta Motivo's humanoid (1024 x 2, d = 256) and one update per 64 env steps, not per 10.
name: fb
z_dim: 64
forward_hidden_dims: [512, 512]
backward_hidden_dims: [256, 256]
actor_hidden_dims: [256, 256]
batch_size: 512
gamma: 0.98
# BFM-Zero's faster rates for F and the actor; B at 1e-4, not 1e-5: a CPU budget has few updates.
forward_lr: 3.0e-4
backward_lr: 1.0e-4
actor_lr: 3.0e-4
tau: 0.01
# A low-dimensional state, as in DeepMind Control (weight 1), not a humanoid's (100).
ortho_coef: 1.0
z_goal_ratio: 0.5
z_resample_steps: 150
actor_std: 0.2
# 1 M transitions in CPU memory: ~0.55 GB for the quadruped's 45-wide policy and 34-wide backward rows.
buffer_capacity: 1000000
warmup_steps: 50000
num_updates: 16
update_every_steps: 1024
num_steps_per_env: 8
action_bound: 1.0
save_interval: 50
save_buffer: false
