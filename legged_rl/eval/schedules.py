"""Command schedules: what the policy is commanded with at each control step of an evaluation.

A command kind (the contract's `command.kind`) registers one schedule class in `kinds.py`: it is
built from the contract's params as `Schedule(params, control_dt_s, rng)` and drives a plain
`evaluate`. Protocols bring their own (the track walk's heading controller). numpy only.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from legged_rl.eval.contract import ContractError, is_number, is_range

if TYPE_CHECKING:
    from legged_rl.eval.robot import Robot


class CommandSchedule:
    """Base class: override `command`; the other hooks default to doing nothing."""

    @staticmethod
    def idle_command(params: dict) -> np.ndarray:
        """The command before the schedule's first (what a robot starts with, and what the
        contract's term sizes are checked with)."""
        raise NotImplementedError

    def reseed(self, rng: np.random.Generator) -> None:
        """An episode's own random stream (the rollout gives each episode one, so an episode's
        commands do not depend on how the earlier ones went); called before `reset`."""
        self.rng = rng

    def reset(self, robot: Robot, episode: int) -> None:
        """An episode starts; the robot is already in its reset state (a schedule that starts
        from a reference state may move it)."""

    def command(self, step: int, robot: Robot) -> np.ndarray:
        """The command for control step `step` (0 = the episode's first), before the policy observes."""
        raise NotImplementedError

    def episode_steps(self, duration_steps: int) -> int:
        """The most control steps an episode may last, given the evaluator's duration in steps."""
        return duration_steps

    def done(self, robot: Robot) -> bool:
        """Whether the episode reached the schedule's end (a walk past the track's end): it then
        ends as "finished"."""
        return False

    def log_fields(self, command: np.ndarray) -> dict:
        """The command as the `/command` MCAP message's fields."""
        return {"command": np.asarray(command).tolist()}


VELOCITY_AXES = ("lin_vel_x", "lin_vel_y", "ang_vel_yaw")
"""Body-frame forward (m/s), left (m/s) and yaw rate (rad/s): the velocity command, in order."""
VELOCITY_PARAMS = (*VELOCITY_AXES, "resample_s", "standing_fraction")


def validate_velocity_params(params: dict) -> None:
    """The `velocity` kind's params: [lo, hi] per axis, resample_s > 0, standing_fraction in [0, 1]."""
    missing = [k for k in VELOCITY_PARAMS if k not in params]
    unknown = sorted(k for k in params if k not in VELOCITY_PARAMS)
    if missing or unknown:
        what = "lack " + ", ".join(missing) if missing else "have unknown " + ", ".join(unknown)
        raise ContractError(f"velocity command params {what} (expected {', '.join(VELOCITY_PARAMS)})")
    for axis in VELOCITY_AXES:
        r = params[axis]
        if not is_range(r):
            raise ContractError(
                f"velocity command range '{axis}' is {r!r}; it must be [lo, hi] with lo <= hi"
            )
    if not (is_number(params["resample_s"]) and params["resample_s"] > 0):
        raise ContractError(f"velocity command resample_s is {params['resample_s']!r}; it must be > 0")
    if not (is_number(params["standing_fraction"]) and 0.0 <= params["standing_fraction"] <= 1.0):
        raise ContractError(
            f"velocity command standing_fraction is {params['standing_fraction']!r}; it must be in [0, 1]"
        )


def sample_command(params: dict, rng: np.random.Generator) -> np.ndarray:
    """One velocity command drawn uniformly from the params' ranges; standing still (zero) at the
    params' standing fraction. Draws four numbers from `rng` each time."""
    cmd = np.array([rng.uniform(*params[axis]) for axis in VELOCITY_AXES])
    return np.zeros(3) if rng.uniform() < params["standing_fraction"] else cmd


class VelocitySchedule(CommandSchedule):
    """The `velocity` kind: a new seeded random command at every episode start and every
    `resample_s`, as in training, drawn from the episode's own stream (see `reseed`)."""

    def __init__(self, params: dict, control_dt_s: float, rng: np.random.Generator) -> None:
        self.params, self.rng = params, rng
        self.resample_steps = max(1, int(round(params["resample_s"] / control_dt_s)))
        self.current = self.idle_command(params)

    @staticmethod
    def idle_command(params: dict) -> np.ndarray:
        return np.zeros(3)

    def command(self, step: int, robot: Robot) -> np.ndarray:
        if step % self.resample_steps == 0:
            self.current = sample_command(self.params, self.rng)
        return self.current

    def log_fields(self, command: np.ndarray) -> dict:
        return {"vx": command[0], "vy": command[1], "yaw_rate": command[2]}


class HeadingSchedule(CommandSchedule):
    """Walk forward at a fixed speed while a proportional controller on heading holds the robot on
    +x (as a joystick user would); the walk is done once the base is past `end_x_m`."""

    def __init__(
        self, speed_mps: float, heading_gain: float, end_x_m: float, max_yaw_rate_radps: float = 1.0
    ) -> None:
        self.speed_mps, self.heading_gain, self.end_x_m = speed_mps, heading_gain, end_x_m
        self.max_yaw_rate_radps = max_yaw_rate_radps

    idle_command = VelocitySchedule.idle_command
    log_fields = VelocitySchedule.log_fields

    def command(self, step: int, robot: Robot) -> np.ndarray:
        yaw_rate = np.clip(
            -self.heading_gain * robot.heading(), -self.max_yaw_rate_radps, self.max_yaw_rate_radps
        )
        return np.array([self.speed_mps, 0.0, yaw_rate])

    def done(self, robot: Robot) -> bool:
        return bool(robot.base_position()[0] > self.end_x_m)
