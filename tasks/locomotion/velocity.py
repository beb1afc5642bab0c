"""Joystick velocity tracking: follow (vx, vy, yaw rate) commands on flat ground.

Everything generic (PD, resets, commands, observations, falls) is the env core's; this file picks
the reward terms. Terrain, randomisation and pushes are env-core features chosen in config.
"""

from __future__ import annotations

import torch

from legged_rl.compose import UserError
from legged_rl.config import TrainConfig
from legged_rl.envs.commands import VelocityCommand
from legged_rl.envs.legged_env import LeggedEnv
from tasks.locomotion import rewards


class VelocityTask(LeggedEnv):
    reward_functions = {
        name: getattr(rewards, name)
        for name in (
            *rewards.REGULARISERS,
            "track_lin_vel_xy",
            "track_ang_vel_z",
            "feet_air_time",
            "base_height",
            "feet_clearance",
            "gait_contact",
            "stand_still",
            "joint_deviation",
        )
    }

    def __init__(self, cfg: TrainConfig, num_envs: int | None = None) -> None:
        robot, task = cfg.robot, cfg.task
        unknown = sorted(set(task.deviation_joints) - set(robot.joint_names))
        if unknown:
            raise UserError(f"task.deviation_joints {unknown} are not policy joints")
        names = task.deviation_joints or robot.joint_names
        self.deviation_joint_idx = torch.as_tensor([robot.joint_names.index(j) for j in names])
        super().__init__(cfg, num_envs)

    def make_command(self) -> VelocityCommand:
        return VelocityCommand(self.task_cfg.commands, self.num_envs, self.control_dt_s, self.generator)
