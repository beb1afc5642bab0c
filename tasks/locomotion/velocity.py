"""Joystick velocity tracking: follow (vx, vy, yaw rate) commands on flat ground.

Everything generic (PD, resets, commands, observations, falls) is the env core's; this file picks
the reward terms. Terrain, randomisation and pushes come with the locomotion issue.
"""

from __future__ import annotations

from legged_rl.envs.legged_env import LeggedEnv
from tasks.locomotion import rewards


class VelocityTask(LeggedEnv):
    reward_functions = {
        name: getattr(rewards, name)
        for name in (
            "track_lin_vel_xy",
            "track_ang_vel_z",
            "lin_vel_z",
            "ang_vel_xy",
            "flat_orientation",
            "torques",
            "joint_acc",
            "action_rate",
            "feet_air_time",
            "termination",
        )
    }
