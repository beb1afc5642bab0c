"""Joystick velocity tracking: follow (vx, vy, yaw rate) commands on flat ground.

Everything generic (PD, resets, commands, observations, falls) is the env core's; this file picks
the reward terms. Terrain, randomisation and pushes are env-core features chosen in config.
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
            "base_height",
            "feet_slip",
            "feet_clearance",
            "undesired_contacts",
            "self_collision",
            "joint_limits",
            "gait_contact",
            "stand_still",
            "alive",
            "joint_deviation",
            "termination",
        )
    }
