"""Command schedules: what the policy is commanded with at each control step of an evaluation.

A command kind (the contract's `command.kind`) registers one schedule class in `kinds.py`: it is
built from the contract's params as `Schedule(params, control_dt_s, rng)` and drives a plain
`evaluate`. Protocols bring their own (the track walk's heading controller). Every hook that runs
in a step is given that step's index t (0 = the episode's first control step), the one index the
rollout runs on. numpy only.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from legged_rl.eval.robot import Robot


class CommandSchedule:
    """Base class: override `command`; the other hooks default to doing nothing."""

    def reseed(self, rng: np.random.Generator) -> None:
        """An episode's own random stream (the rollout gives each episode one, so an episode's
        commands do not depend on how the earlier ones went); called before `reset`."""
        self.rng = rng

    def reset(self, robot: Robot, episode: int) -> None:
        """An episode starts; the robot is already in its reset state (a schedule that starts
        from a reference state may move it)."""

    def command(self, step: int, robot: Robot) -> np.ndarray:
        """The command for control step `step`, before the policy observes."""
        raise NotImplementedError

    def episode_steps(self, duration_steps: int) -> int:
        """The most control steps an episode may last, given the evaluator's duration in steps."""
        return duration_steps

    def done(self, robot: Robot) -> bool:
        """Whether the episode reached the schedule's end (a walk past the track's end): it then
        ends as "finished"."""
        return False

    def log_fields(self, command: np.ndarray, step: int) -> dict:
        """Step `step`'s command as the `/command` MCAP message's fields."""
        return {"command": np.asarray(command).tolist()}
