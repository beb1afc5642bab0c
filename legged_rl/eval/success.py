"""Sim2sim success: the one definition tests, benchmarks and `legged-rl eval --success` share.

10 seeded episodes of 20 s on the target model, random commands drawn from at least the ranges
below (standing included at the contract's fraction); success = no fall, and velocity tracking
RMSE pooled over all episodes under 0.2 m/s (planar linear) and 0.3 rad/s (yaw rate).

It is `evaluate` (the shared rollout, the velocity schedule and scorers) with these settings, then
`judge` over its per-episode scores. Velocity policies only.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from legged_rl.eval.kinds import require_kind
from legged_rl.eval.sim2sim import EvalSettings, evaluate, load_policy, write_report


def _humanoid_ranges() -> dict[str, list[float]]:
    return {"lin_vel_x": [-0.5, 1.0], "lin_vel_y": [-0.3, 0.3], "ang_vel_yaw": [-1.0, 1.0]}


QUADRUPED_RANGES = {"lin_vel_x": [-1.0, 1.0], "lin_vel_y": [-0.3, 0.3], "ang_vel_yaw": [-1.0, 1.0]}


@dataclass
class SuccessCriteria:
    episodes: int = 10
    duration_s: float = 20.0
    command_ranges: dict[str, list[float]] = field(default_factory=_humanoid_ranges)
    max_lin_vel_rmse_mps: float = 0.2
    max_yaw_rate_rmse_radps: float = 0.3


def criteria_for(robot: str) -> SuccessCriteria:
    """Quadrupeds are asked for vx in [-1, 1]; humanoids for [-0.5, 1]."""
    ranges = QUADRUPED_RANGES if "quad" in robot else _humanoid_ranges()
    return SuccessCriteria(command_ranges={k: list(v) for k, v in ranges.items()})


def pooled_rmse(per_episode: list[dict], key: str) -> float:
    """RMSE over every step of every episode, weighting episodes by how long they ran."""
    weights = np.array([e["survival_time_s"] for e in per_episode])
    mse = np.array([e[key] ** 2 for e in per_episode])
    return float(np.sqrt(np.sum(weights * mse) / max(np.sum(weights), 1e-12)))


def judge(report: dict, criteria: SuccessCriteria) -> dict:
    """The verdict on an evaluation report: each criterion's measured value and whether it passed."""
    lin = pooled_rmse(report["per_episode"], "lin_vel_rmse_mps")
    yaw = pooled_rmse(report["per_episode"], "yaw_rate_rmse_radps")
    checks = {
        "no_fall": report["falls"] == 0,
        "lin_vel_rmse": lin < criteria.max_lin_vel_rmse_mps,
        "yaw_rate_rmse": yaw < criteria.max_yaw_rate_rmse_radps,
    }
    return {
        "success": all(checks.values()),
        "checks": checks,
        "falls": report["falls"],
        "episodes": report["episodes"],
        "lin_vel_rmse_mps": lin,
        "yaw_rate_rmse_radps": yaw,
        "criteria": {
            "max_lin_vel_rmse_mps": criteria.max_lin_vel_rmse_mps,
            "max_yaw_rate_rmse_radps": criteria.max_yaw_rate_rmse_radps,
            "command_ranges": criteria.command_ranges,
        },
    }


def sim2sim_success(
    policy_path: Path,
    out_dir: Path,
    model_path: Path | None = None,
    criteria: SuccessCriteria | None = None,
    seed: int = 0,
    video: bool = False,
) -> dict:
    """Evaluate under the success protocol; returns the report with its `verdict`."""
    contract = load_policy(Path(policy_path))[1]
    require_kind(contract.command_kind, "velocity", "the success protocol")
    if criteria is None:
        criteria = criteria_for(contract.robot)
    settings = EvalSettings(
        seed=seed,
        episodes=criteria.episodes,
        duration_s=criteria.duration_s,
        video=video,
        command_ranges=criteria.command_ranges,
    )
    report = evaluate(policy_path, out_dir, model_path, settings)
    report["verdict"] = judge(report, criteria)
    write_report(report, out_dir)
    return report
