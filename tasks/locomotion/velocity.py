"""Joystick velocity tracking: follow (vx, vy, yaw rate) commands on flat ground.

Everything generic (PD, resets, commands, observations, falls) is the env core's, and the config
chooses the reward terms (`tasks/locomotion/rewards.py`, the regularisers of
`legged_rl/envs/rewards.py`); this file picks the command. Terrain, randomisation and pushes are
env-core features chosen in config.
"""

from __future__ import annotations

from legged_rl.envs.commands import VelocityCommand
from legged_rl.envs.legged_env import LeggedEnv


class VelocityTask(LeggedEnv):
    def make_command(self) -> VelocityCommand:
        return VelocityCommand(self.task_cfg.commands, self.num_envs, self.control_dt_s, self.generator)
