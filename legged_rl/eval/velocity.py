"""The `velocity` command kind in the evaluator: seeded random commands from the ranges the policy
trained on, a heading controller for the track walk, and the velocity-tracking errors.

Its contract part (the command ranges, the success protocol) is `legged_rl/contract/velocity.py`.
numpy only.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from legged_rl.contract.velocity import VELOCITY_AXES
from legged_rl.eval.schedules import CommandSchedule
from legged_rl.eval.scorers import Scorer

if TYPE_CHECKING:
    from legged_rl.eval.episode import Episode
    from legged_rl.eval.robot import Robot


def sample_command(params: dict, rng: np.random.Generator) -> np.ndarray:
    """One velocity command drawn uniformly from the params' ranges; standing still (zero) at the
    params' standing fraction. Draws four numbers from `rng` each time."""
    cmd = np.array([rng.uniform(*params[axis]) for axis in VELOCITY_AXES])
    return np.zeros(3) if rng.uniform() < params["standing_fraction"] else cmd


def velocity_log_fields(command: np.ndarray) -> dict:
    return {"vx": command[0], "vy": command[1], "yaw_rate": command[2]}


class VelocitySchedule(CommandSchedule):
    """A new seeded random command at every episode start and every `resample_s`, as in training,
    drawn from the episode's own stream (see `reseed`)."""

    def __init__(self, params: dict, control_dt_s: float, rng: np.random.Generator) -> None:
        self.params, self.rng = params, rng
        self.resample_steps = max(1, int(round(params["resample_s"] / control_dt_s)))
        self.current = np.zeros(3)

    def command(self, step: int, robot: Robot) -> np.ndarray:
        if step % self.resample_steps == 0:
            self.current = sample_command(self.params, self.rng)
        return self.current

    def log_fields(self, command: np.ndarray, step: int) -> dict:
        return velocity_log_fields(command)


class HeadingSchedule(CommandSchedule):
    """Walk forward at a fixed speed while a proportional controller on heading holds the robot on
    +x (as a joystick user would); the walk is done once the base is past `end_x_m`."""

    def __init__(
        self, speed_mps: float, heading_gain: float, end_x_m: float, max_yaw_rate_radps: float = 1.0
    ) -> None:
        self.speed_mps, self.heading_gain, self.end_x_m = speed_mps, heading_gain, end_x_m
        self.max_yaw_rate_radps = max_yaw_rate_radps

    def command(self, step: int, robot: Robot) -> np.ndarray:
        yaw_rate = np.clip(
            -self.heading_gain * robot.heading(), -self.max_yaw_rate_radps, self.max_yaw_rate_radps
        )
        return np.array([self.speed_mps, 0.0, yaw_rate])

    def done(self, robot: Robot) -> bool:
        return bool(robot.base_position()[0] > self.end_x_m)

    def log_fields(self, command: np.ndarray, step: int) -> dict:
        return velocity_log_fields(command)


class VelocityScorer(Scorer):
    """RMSE of the base's planar velocity (m/s) and yaw rate (rad/s) against the command, over every
    simulated step."""

    def __init__(self, params: dict | None = None) -> None:
        self.lin_sq: list[float] = []
        self.yaw_sq: list[float] = []

    def reset(self, robot: Robot) -> None:
        self.lin_sq, self.yaw_sq = [], []

    def after_step(self, robot: Robot, step: int) -> None:
        lin, yaw_rate = robot.base_velocity()
        self.lin_sq.append(float(np.sum((lin - robot.command[:2]) ** 2)))
        self.yaw_sq.append((yaw_rate - robot.command[2]) ** 2)

    def score(self, episode: Episode) -> dict:
        return {
            "lin_vel_rmse_mps": float(np.sqrt(np.mean(self.lin_sq))),
            "yaw_rate_rmse_radps": float(np.sqrt(np.mean(self.yaw_sq))),
        }
