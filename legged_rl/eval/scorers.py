"""Scorers: per-step metrics accumulated over an episode, summarised per episode and per report.

The rollout calls each scorer's hooks in order every control step, with that step's index t (0 =
the episode's first); `score` turns an episode into a dict of metrics (the report's `per_episode`
rows merge every scorer's), and `summarise` turns the episodes' dicts into the report's headline
numbers (by default each metric's mean over episodes). A command kind registers the scorer of its
command in `kinds.py`, built as `Scorer(params)`; the others here apply to any kind. numpy only.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from legged_rl.eval.episode import Episode
    from legged_rl.eval.policy import Policy
    from legged_rl.eval.robot import Robot


class Scorer:
    """Base class: override the hooks you need and `score`."""

    def reset(self, robot: Robot) -> None:
        """An episode starts (after the robot and the schedule reset)."""

    def before_step(self, robot: Robot, policy: Policy, step: int) -> None:
        """The policy has acted on step `step`'s observation; the physics has not stepped yet."""

    def after_step(self, robot: Robot, step: int) -> None:
        """Control step `step` has been simulated (before any push and the fall check)."""

    def score(self, episode: Episode) -> dict:
        """This episode's metrics, from what the hooks accumulated and how the episode ended."""
        raise NotImplementedError

    def summarise(self, episodes: list[dict]) -> dict:
        """The report's numbers over this scorer's per-episode dicts: each metric's mean over the
        episodes that have it (None where none has: a report holds no NaN)."""
        return {key: mean_of([e[key] for e in episodes]) for key in episodes[0]} if episodes else {}


def mean_of(values: list[float | None]) -> float | None:
    """The mean of the values that are not None; None where all are."""
    present = [v for v in values if v is not None]
    return float(np.mean(present)) if present else None


class SurvivalScorer(Scorer):
    """How long each episode ran and whether it ended in a fall (an exploded simulation is one)."""

    def score(self, episode: Episode) -> dict:
        return {
            "episode": episode.index,
            "survival_time_s": episode.survival_time_s,
            "fell": episode.outcome == "fell",
            "exploded": episode.exploded,
        }

    def summarise(self, episodes: list[dict]) -> dict:
        return {
            "survival_time_s": float(np.mean([e["survival_time_s"] for e in episodes])),
            "falls": int(sum(e["fell"] for e in episodes)),
            "explosions": int(sum(e["exploded"] for e in episodes)),
        }


class EffortScorer(Scorer):
    """Mean absolute joint torque (N·m) and mean mechanical power sum |τ·q̇| (W) of the policy joints,
    over every physics substep: τ is the torque the actuators applied during the substep (the PD law
    on its starting state, clipped), q̇ the joint velocity it was computed at."""

    def __init__(self) -> None:
        self.torque_abs: list[np.ndarray] = []
        self.power: list[np.ndarray] = []

    def reset(self, robot: Robot) -> None:
        self.torque_abs, self.power = [], []

    def after_step(self, robot: Robot, step: int) -> None:
        tau = robot.joint_torque()  # (substeps, joints)
        self.torque_abs.append(np.mean(np.abs(tau), axis=1))
        self.power.append(np.sum(np.abs(tau * robot.substep_joint_vel), axis=1))

    def score(self, episode: Episode) -> dict:
        torque, power = np.concatenate(self.torque_abs), np.concatenate(self.power)
        if not torque.size:  # the first substep exploded (and was undone): nothing was applied
            return {"mean_abs_torque_nm": None, "mean_mech_power_w": None}
        return {"mean_abs_torque_nm": float(np.mean(torque)), "mean_mech_power_w": float(np.mean(power))}


class EstimateScorer(Scorer):
    """For a policy with an `estimate` output (DreamWaq): its error against the simulator's truth of
    the state it observed; nothing for a policy without one."""

    def __init__(self) -> None:
        self.estimate_sq: list[float] = []
        self.truth_sq: list[float] = []

    def reset(self, robot: Robot) -> None:
        self.estimate_sq, self.truth_sq = [], []

    def before_step(self, robot: Robot, policy: Policy, step: int) -> None:
        if policy.estimate is not None:  # scored against the state the policy observed
            truth = policy.true_estimates(robot.state())
            self.estimate_sq.append(float(np.sum((policy.estimate - truth) ** 2)))
            self.truth_sq.append(float(np.sum(truth**2)))

    def score(self, episode: Episode) -> dict:
        return estimate_errors(self.estimate_sq, self.truth_sq)


def estimate_errors(estimate_sq: list[float], truth_sq: list[float]) -> dict[str, float]:
    """RMSE of the policy's estimate against the simulator, and of a predictor that always says zero
    (the bar an estimator must clear); empty for a policy without an estimate."""
    if not estimate_sq:
        return {}
    return {
        "estimate_rmse": float(np.sqrt(np.mean(estimate_sq))),
        "estimate_zero_predictor_rmse": float(np.sqrt(np.mean(truth_sq))),
    }
