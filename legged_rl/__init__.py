"""legged_rl: GPU-free reinforcement learning for legged robots on MuJoCo."""

import os

# Headless offscreen rendering by default (software EGL works on machines without a screen).
os.environ.setdefault("MUJOCO_GL", "egl")

__version__ = "0.1.0"
