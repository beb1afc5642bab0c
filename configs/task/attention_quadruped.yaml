defaults:
  - velocity_schema
  - velocity_rough_quadruped
  - override /terrain@_global_.terrain: stepping_stones
  - override /algo@_global_.algo: ppo_attention
  - _self_

# Issue 25's attention-based map encoding on the quadruped: velocity commands mostly forward over
# stepping stones (configs/terrain/stepping_stones.yaml, with its curriculum), the policy reading
# proprioception and an egocentric elevation map a robot could have (task.height_map: ray-cast,
# lagged, drifting, with dropped points and their mask), the critic the simulator's truth and the
# exact height scan. The map is 0.96 m along the heading (0.28 m behind the base to 0.68 m ahead,
# where the front feet land next) by 0.64 m across at 8 cm, 13 x 9 points: a 20 cm stone is 2-3
# points across, a 15 cm gap 2. (At 5 cm, 25 x 17 points, the update took 4-5x longer on 2 cores:
# docs/perception.md.)
name: attention_quadruped
entry_point: tasks.locomotion.velocity:VelocityTask
description: Go1-class quadruped crosses stepping stones with an attention-encoded elevation map (He et al. 2025)
commands:
  lin_vel_x: [0.3, 0.8]
  lin_vel_y: [-0.2, 0.2]
  ang_vel_yaw: [-0.5, 0.5]
  resample_s: 10.0
  standing_fraction: 0.0
success_command_ranges:
  lin_vel_x: [0.3, 0.8]
  lin_vel_y: [-0.2, 0.2]
  ang_vel_yaw: [-0.5, 0.5]
height_map:
  size_x_m: 0.96
  size_y_m: 0.64
  resolution_m: 0.08
  center_x_m: 0.2
  offset_m: 0.3
  ray_start_m: 0.5
  max_range_m: 1.2
  noise_m: 0.01
  dropout: 0.02
  latency_steps: [0, 2]
  drift_xy_m: 0.02
  drift_z_m: 0.02
# A foot in a pit ends the episode as a fall would (`fall` reads the pit's floor under the base).
terminations:
  fall: {}
  stepped_into_gap: {}
# The quadruped's rewards with legged_gym's only-positive rule: each step's sum, the termination term
# aside, is clipped at 0. Early on the penalties (about -0.03 a step) outweigh the tracking reward;
# without the clip, with termination -10 the attention policy learnt to fall within 0.3 s (30
# iterations, 64 envs, seed 1), and with -200 every policy of this task learnt to stand still
# (session 18, 600 iterations of 256 envs: in sim2sim on flat ground the blind one's speed error
# was 0.76 m/s for commands of 0.3-0.8 m/s, and no policy moved 15 cm on any stone course).
only_positive_rewards: true
observations:
  policy:
    noise: true
    terms:
      - {name: base_ang_vel, scale: 0.25, noise: 0.2}
      - {name: projected_gravity, scale: 1.0, noise: 0.05}
      - {name: velocity_command, scale: 1.0}
      - {name: joint_pos_rel, scale: 1.0, noise: 0.01}
      - {name: joint_vel, scale: 0.05, noise: 1.5}
      - {name: last_action, scale: 1.0}
      - {name: height_map, scale: 1.0, clip: 1.0}
      - {name: height_map_mask, scale: 1.0}
