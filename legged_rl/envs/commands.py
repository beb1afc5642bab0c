"""Command terms: what a task asks of the robot, one small interface for every family.

The env core builds the term its task names (`LeggedEnv.make_command`), resets it with the envs,
steps it once per control step, and asks it for a reset state (a tracker starts on its reference)
and for the contract's `command` block. Observation terms read the term's state through the env
(`env.velocity_command`, `env.motion`).
"""

from __future__ import annotations

import torch

from legged_rl.config import CommandConfig
from legged_rl.contract.velocity import velocity_command_block


class CommandTerm:
    """Per-env command state. Subclasses set `kind` and override what they need."""

    kind: str = ""

    def reset(self, ids: torch.Tensor) -> None:
        """Start new episodes for envs `ids` (after their physics state was reset)."""

    def step(self) -> None:
        """Advance one control step (after physics)."""

    def reset_state(self, ids: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor] | None:
        """(qpos, qvel) to reset envs `ids` to, or None for the env's default-pose reset."""
        return None

    def finished(self) -> torch.Tensor:
        """(num_envs,) bool: envs whose command has run out (a clip's end); they time out."""
        return torch.zeros(self.num_envs, dtype=torch.bool)

    def planar_velocity(self, ids: torch.Tensor) -> torch.Tensor:
        """(len(ids), 2) base-frame velocity the envs were asked for (the terrain curriculum's yardstick)."""
        return torch.zeros(len(ids), 2, dtype=torch.float64)

    def contract(self) -> dict:
        """The exported policy's `command` block: {kind, params}."""
        raise NotImplementedError

    def episode_log(self, ids: torch.Tensor, terminated: torch.Tensor) -> dict:
        """The term's own statistics for the training log, when the episodes of envs `ids` end
        (`terminated`: (num_envs,) bool, those that failed). A value is a number, or a 1-D tensor of
        per-episode values that the log averages over every episode of the iteration."""
        return {}

    def state_dict(self) -> dict:
        """What a checkpoint keeps of the term (statistics that outlive episodes)."""
        return {}

    def load_state_dict(self, state: dict) -> None:
        pass


class VelocityCommand(CommandTerm):
    """Holds `command` (num_envs, 3): (vx, vy) in the base frame and the yaw rate, tracked against the
    base frame's velocities (not the yaw frame's); a fraction of resamples stand still."""

    kind = "velocity"

    def __init__(self, cfg: CommandConfig, num_envs: int, control_dt_s: float, generator: torch.Generator):
        self.cfg = cfg
        self.num_envs = num_envs
        self.generator = generator
        self.resample_steps = max(1, round(cfg.resample_s / control_dt_s))
        ranges = [cfg.lin_vel_x, cfg.lin_vel_y, cfg.ang_vel_yaw]
        self.low = torch.tensor([r[0] for r in ranges], dtype=torch.float64)
        self.high = torch.tensor([r[1] for r in ranges], dtype=torch.float64)
        self.command = torch.zeros(num_envs, 3, dtype=torch.float64)
        self.steps_left = torch.zeros(num_envs, dtype=torch.long)

    def reset(self, ids: torch.Tensor) -> None:
        self.resample(ids)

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

    def planar_velocity(self, ids: torch.Tensor) -> torch.Tensor:
        return self.command[ids, :2]

    def contract(self) -> dict:
        c = self.cfg
        ranges = {
            "lin_vel_x": list(c.lin_vel_x),
            "lin_vel_y": list(c.lin_vel_y),
            "ang_vel_yaw": list(c.ang_vel_yaw),
        }
        return velocity_command_block(ranges, c.resample_s, c.standing_fraction)
