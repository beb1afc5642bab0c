# Quadruped (assets/robots/quadruped): a Go1-class 12-joint quadruped, ~12.1 kg. Joint order is the
# policy's action order, FL, FR, RL, RR x (hip, thigh, calf); it is also the MJCF's order.
name: quadruped
mjcf: assets/robots/quadruped/quadruped.xml
# Same robot built the way its hardware differs (contacts, joint friction, armature, payload).
sim2sim_mjcf: assets/robots/quadruped/quadruped_hw.xml
joint_names: [
  FL_hip_joint, FL_thigh_joint, FL_calf_joint,
  FR_hip_joint, FR_thigh_joint, FR_calf_joint,
  RL_hip_joint, RL_thigh_joint, RL_calf_joint,
  RR_hip_joint, RR_thigh_joint, RR_calf_joint]
# The MJCF's "home" keyframe: hips 0.1 rad outward, thigh 0.9, calf -1.8.
default_joint_pos: [0.1, 0.9, -1.8, -0.1, 0.9, -1.8, 0.1, 0.9, -1.8, -0.1, 0.9, -1.8]
# MuJoCo Playground's Go1 joystick gains (Kp 35 N·m/rad, Kd 0.5 N·m·s/rad). legged_gym's softer 20
# lets this 12 kg robot sag ~8 cm onto its rear knees at zero action (tests/test_quadruped_asset.py);
# at 35 it stands, which shortens the first minutes of training.
kp: [35.0, 35.0, 35.0, 35.0, 35.0, 35.0, 35.0, 35.0, 35.0, 35.0, 35.0, 35.0]
kd: [0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5]
# Unitree Go1 public spec: 23.7 N·m hip and thigh, 35.55 N·m knee (higher calf gear ratio).
torque_limit: [23.7, 23.7, 35.55, 23.7, 23.7, 35.55, 23.7, 23.7, 35.55, 23.7, 23.7, 35.55]
action_scale: 0.25
imu_site: imu
# Sites at the foot spheres' centres (r 0.03, larger than the r 0.022 feet, for touch sensors).
foot_sites: [FL_foot, FR_foot, RL_foot, RR_foot]
# Each foot is a body of its own holding only the foot sphere: its contact is the foot's.
foot_bodies: [FL_foot, FR_foot, RL_foot, RR_foot]
# The other colliding bodies: trunk box, thigh capsules (knees), calf capsules (shins).
undesired_contact_bodies: [trunk, FL_thigh, FR_thigh, RL_thigh, RR_thigh, FL_calf, FR_calf, RL_calf, RR_calf]
# Feet touch the floor at a trunk height of 0.2775 m in the home pose (computed from the
# kinematics); the reset drops the robot from 1.25 cm above that.
init_base_height_m: 0.29
sim_dt_s: 0.005
decimation: 4
min_base_height_m: 0.15
max_tilt_rad: 1.0
