"""Motion clips: one NPZ clip format (`clip.MotionClip`), readers for published data (G1 Moves CSV and
NPZ, human mocap), forward kinematics, time lookup and resampling, feasibility checks, rendering, and
the `legged-rl motion` command. Quaternions are w x y z everywhere; the world is z-up, in metres."""
