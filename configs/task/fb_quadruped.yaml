defaults:
  - fb_schema
  - override /robot@_global_.robot: quadruped
  # FB by default; the per-prompt PPO baselines: algo=ppo task.reward_prompt=<prompt>.
  - override /algo@_global_.algo: fb

# Reward-free Go1-class quadruped for forward-backward (FB) agents, prompted zero-shot and compared
# with PPO trained on each prompt's reward alone (`algo=ppo task.reward_prompt=<prompt>`). The
# quadruped stands with its base ~0.24-0.28 m above the ground and falls below 0.15 m.
name: fb_quadruped
description: Go1-class quadruped (12 joints) reward-free for FB agents, prompted to stand, walk, turn and crouch
entry_point: tasks.fb.fb_task:FBTask
episode_length_s: 10.0
# The actor and F read the base's linear velocity: the walk and turn prompts are defined on it and
# an FB policy has no history to estimate it from. On hardware a state estimator (DreamWaq's, or
# leg odometry) would supply it; hence a privileged policy.
privileged_policy: true
observations:
  policy:
    noise: true
    terms:
      - {name: base_lin_vel, scale: 2.0, noise: 0.05}
      - {name: base_ang_vel, scale: 0.25, noise: 0.1}
      - {name: projected_gravity, scale: 1.0, noise: 0.02}
      - {name: joint_pos_rel, scale: 1.0, noise: 0.01}
      - {name: joint_vel, scale: 0.05, noise: 0.5}
      - {name: last_action, scale: 1.0}
  # FB learns no critic of its own; a PPO baseline (task.reward_prompt) uses this one.
  critic:
    terms:
      - {name: base_lin_vel, scale: 2.0}
      - {name: base_ang_vel, scale: 0.25}
      - {name: projected_gravity, scale: 1.0}
      - {name: base_height, scale: 1.0}
      - {name: joint_pos_rel, scale: 1.0}
      - {name: joint_vel, scale: 0.05}
      - {name: last_action, scale: 1.0}
      - {name: foot_contact, scale: 1.0}
      - {name: friction_scale, scale: 1.0}
      - {name: added_mass, scale: 1.0}
  # What B reads and the prompt rewards are computed from (legged_rl/terms/prompts.py), noise-free.
  backward:
    terms:
      - {name: base_lin_vel, scale: 1.0}
      - {name: base_ang_vel, scale: 1.0}
      - {name: projected_gravity, scale: 1.0}
      - {name: base_height, scale: 1.0}
      - {name: joint_pos_rel, scale: 1.0}
      - {name: joint_vel, scale: 0.05}
# Registered terms (legged_rl/terms/registry.py): rewards are `name: weight` or
# `name: {weight: W, params: {...}}`; any termination that fires ends the episode (time-outs don't).
terminations:
  fall: {}  # base below robot.min_base_height_m or tilted past robot.max_tilt_rad
rewards: {}
prompts:
  stand_still: {reward: stand_still}
  walk: {reward: walk, params: {vx: 0.5}}
  walk_fast: {reward: walk, params: {vx: 1.0}}
  walk_back: {reward: walk, params: {vx: -0.3}}
  turn_left: {reward: turn, params: {yaw_rate: 1.0}}
  crouch: {reward: crouch, params: {height: 0.19}}
# Light randomisation: friction, payload and motor strength; no pushes (a push is not the policy's
# doing, and would blur what a reward prompt rewards).
randomization:
  friction: [0.7, 1.3]
  added_base_mass_kg: [-0.5, 1.0]
  kp_scale: [0.95, 1.05]
  kd_scale: [0.95, 1.05]
