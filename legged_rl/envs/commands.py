"""Velocity command generator: (vx, vy, yaw rate) per env, resampled on a timer."""

from __future__ import annotations

import torch

from legged_rl.config import CommandConfig


class VelocityCommand:
    """Holds `command` (num_envs, 3) in the base yaw frame; a fraction of resamples stand still."""

    def __init__(self, cfg: CommandConfig, num_envs: int, control_dt_s: float, generator: torch.Generator):
        self.cfg = cfg
        self.generator = generator
        self.resample_steps = max(1, round(cfg.resample_s / control_dt_s))
        ranges = [cfg.lin_vel_x, cfg.lin_vel_y, cfg.ang_vel_yaw]
        self.low = torch.tensor([r[0] for r in ranges], dtype=torch.float64)
        self.high = torch.tensor([r[1] for r in ranges], dtype=torch.float64)
        self.command = torch.zeros(num_envs, 3, dtype=torch.float64)
        self.steps_left = torch.zeros(num_envs, dtype=torch.long)

    def resample(self, ids: torch.Tensor) -> None:
        n = len(ids)
        if n == 0:
            return
        u = torch.rand(n, 3, generator=self.generator, dtype=torch.float64)
        cmd = self.low + u * (self.high - self.low)
        standing = torch.rand(n, generator=self.generator, dtype=torch.float64) < self.cfg.standing_fraction
        cmd[standing] = 0.0
        self.command[ids] = cmd
        self.steps_left[ids] = self.resample_steps

    def step(self) -> None:
        """Count down one control step and resample the envs whose timer ran out."""
        self.steps_left -= 1
        self.resample((self.steps_left <= 0).nonzero().squeeze(-1))
