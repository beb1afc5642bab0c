# TinyQuad (assets/robots/tiny_quad): 8 joints, ~2.5 kg. Joint order is the policy's action order.
name: tiny_quad
mjcf: assets/robots/tiny_quad/tiny_quad.xml
joint_names: [FL_hip, FL_knee, FR_hip, FR_knee, RL_hip, RL_knee, RR_hip, RR_knee]
default_joint_pos: [0.6, -1.2, 0.6, -1.2, 0.6, -1.2, 0.6, -1.2]
kp: [20.0, 20.0, 20.0, 20.0, 20.0, 20.0, 20.0, 20.0]
kd: [0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5]
torque_limit: [4.0, 4.0, 4.0, 4.0, 4.0, 4.0, 4.0, 4.0]
action_scale: 0.25
imu_site: imu
foot_sites: [FL_foot, FR_foot, RL_foot, RR_foot]
# Only the feet collide on the calves, so a calf's contact is its foot's.
foot_bodies: [FL_calf, FR_calf, RL_calf, RR_calf]
init_base_height_m: 0.21
sim_dt_s: 0.005
decimation: 4
min_base_height_m: 0.09
max_tilt_rad: 1.0
