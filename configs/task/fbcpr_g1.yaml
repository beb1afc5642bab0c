defaults:
  - fb_schema
  - override /robot@_global_.robot: g1_fb
  - override /algo@_global_.algo: fb_cpr

# Reward-free Unitree G1 (29 joints) for FB-CPR (BFM-Zero-style): forward-backward representations
# regularised towards the G1 Moves clips and DeepMimic's walk retargeted to the G1, then prompted
# zero-shot to stand, walk, turn, crouch or raise a hand, to reach a pose, or to track a clip.
# The held-out clips are kept from the expert set: goal and tracking prompts are judged on them.
name: fbcpr_g1
description: Unitree G1 (29 joints) reward-free for FB-CPR, regularised by G1 motion clips, prompted zero-shot
entry_point: tasks.fb.fb_task:FBTask
episode_length_s: 10.0
# Privileged, like fb_quadruped: the walk and turn prompts are defined on the base velocity and an
# FB policy has no history to estimate it from (a state estimator would supply it on hardware).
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
  critic:
    terms:
      - {name: base_lin_vel, scale: 2.0}
      - {name: base_ang_vel, scale: 0.25}
      - {name: projected_gravity, scale: 1.0}
      - {name: base_height, scale: 1.0}
      - {name: joint_pos_rel, scale: 1.0}
      - {name: joint_vel, scale: 0.05}
      - {name: last_action, scale: 1.0}
  # What B and the discriminator read, what expert clips are encoded into, and what prompt rewards are
  # computed from: noise-free.
  backward:
    terms:
      - {name: base_lin_vel, scale: 1.0}
      - {name: base_ang_vel, scale: 1.0}
      - {name: projected_gravity, scale: 1.0}
      - {name: base_height, scale: 1.0}
      - {name: hand_height, scale: 1.0}
      - {name: joint_pos_rel, scale: 1.0}
      - {name: joint_vel, scale: 0.05}
hand_sites: [left_palm, right_palm]
# Not a task reward: BFM-Zero's reward shaping, the same for every prompt. An auxiliary critic
# learns the value of these regularisers (algo.aux) and the actor adds it to the FB and discriminator
# values: falling costs 2 per fall (weight x control dt), leaving the soft joint range a little.
# Registered terms (legged_rl/terms/registry.py): rewards are `name: weight` or
# `name: {weight: W, params: {...}}`; any termination that fires ends the episode (time-outs don't).
terminations:
  fall: {}  # base below robot.min_base_height_m or tilted past robot.max_tilt_rad
rewards:
  termination: -100.0
  joint_limits: -1.0
prompts:
  stand_still: {reward: stand_still}
  walk: {reward: walk, params: {vx: 0.5}}
  turn_left: {reward: turn, params: {yaw_rate: 0.5}}
  crouch: {reward: crouch, params: {height: 0.6, height_sigma: 0.05}}
  raise_hand: {reward: raise_hand, params: {height: 1.2}}
expert_clips:
  - g1/g1_moves/dance/*.csv
  - g1/g1_moves/karate/*.csv
  - g1/g1_moves/bonus/*.csv
  - assets/motions/g1/deepmimic_walk.npz
# Half the episodes start at a random frame of the expert clips (reference-state initialisation, as
# the tracker does): 1 M steps from the default pose alone never left it upright (docs/fb.md).
reset_from_clips: 0.5
heldout_clips:
  - g1/g1_moves/bonus/B_HandsUp.csv
  - g1/g1_moves/dance/J_ShortDance16_JazzWalk.csv
  - g1/g1_moves/karate/M_ShortMove14.csv
  - assets/motions/g1/deepmimic_spinkick.npz
randomization:
  friction: [0.5, 1.3]
  base_com_offset_m: 0.02
  joint_damping_scale: [0.0, 1.5]
  armature_scale: [0.4, 2.8]
