"""Sim2sim success: the one definition tests, benchmarks and `legged-rl eval --success` share.

Seeded episodes (10 of 20 s by default) on the target model, random commands drawn from the
policy's own success ranges (standing included at the contract's fraction); success = no fall, and
velocity tracking RMSE pooled over all episodes under 0.2 m/s (planar linear) and 0.3 rad/s (yaw
rate) by default. The numbers come from the contract's `success` block where it has one, else the
defaults above over the command ranges the policy trained with; the verdict says which.

It is `evaluate` (the shared rollout, the velocity schedule and scorers) with these settings, then
`judge` over its per-episode scores. Velocity policies only.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from legged_rl.contract.rules import is_number
from legged_rl.contract.schema import Contract
from legged_rl.contract.velocity import VELOCITY_AXES
from legged_rl.errors import UserError
from legged_rl.eval.kinds import require_kind
from legged_rl.eval.perturbation import Perturbation
from legged_rl.eval.sim2sim import EvalSettings, evaluate, load_policy, write_report

FROM_CONTRACT = "contract.success"
FROM_TRAINING = "training ranges"


@dataclass
class SuccessCriteria:
    episodes: int = 10
    duration_s: float = 20.0
    command_ranges: dict[str, list[float]] = field(default_factory=dict)
    """{lin_vel_x, lin_vel_y, ang_vel_yaw: [lo, hi]}; {} uses the policy's training ranges."""
    max_lin_vel_rmse_mps: float = 0.2
    max_yaw_rate_rmse_radps: float = 0.3
    source: str = ""
    """Where these numbers came from: "contract.success", "training ranges" or "" (given by hand)."""


def criteria_for(contract: Contract) -> SuccessCriteria:
    """The policy's own success criteria: its contract's `success` block, or (older files) the
    default thresholds over the command ranges it trained with."""
    block = contract.success  # {} for files older than contract v5
    if block:
        return SuccessCriteria(
            episodes=int(block["episodes"]),
            duration_s=float(block["duration_s"]),
            command_ranges=_ranges(block["command_ranges"]),
            max_lin_vel_rmse_mps=float(block["max_lin_vel_rmse_mps"]),
            max_yaw_rate_rmse_radps=float(block["max_yaw_rate_rmse_radps"]),
            source=FROM_CONTRACT,
        )
    return SuccessCriteria(command_ranges=_ranges(contract.command_params), source=FROM_TRAINING)


def _ranges(ranges: dict) -> dict[str, list[float]]:
    return {axis: [float(x) for x in ranges[axis]] for axis in VELOCITY_AXES}


def check_thresholds(criteria: SuccessCriteria) -> None:
    """Finite thresholds > 0 (the verdict reports them; a NaN one would pass nothing, silently).
    The episodes and duration are checked as any evaluation's (`EvalSettings`)."""
    for name in ("max_lin_vel_rmse_mps", "max_yaw_rate_rmse_radps"):
        value = getattr(criteria, name)
        if not (is_number(value) and value > 0):
            raise UserError(f"success criterion {name} is {value!r}; it must be a finite number > 0")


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
            "episodes": criteria.episodes,
            "duration_s": criteria.duration_s,
            "source": criteria.source,
        },
    }


def sim2sim_success(
    policy_path: Path,
    out_dir: Path,
    model_path: str | Path | None = None,
    criteria: SuccessCriteria | None = None,
    seed: int = 0,
    video: bool = False,
    perturbation: Perturbation | None = None,
) -> dict:
    """Evaluate under the success protocol (on a perturbed robot if given); returns the report with
    its `verdict`."""
    contract = load_policy(Path(policy_path))[1]
    require_kind(contract.command_kind, "velocity", "the success protocol")
    if criteria is None:
        criteria = criteria_for(contract)
    check_thresholds(criteria)
    settings = EvalSettings(
        seed=seed,
        episodes=criteria.episodes,
        duration_s=criteria.duration_s,
        video=video,
        command_ranges=criteria.command_ranges or None,
        perturbation=perturbation or Perturbation(),
    )
    report = evaluate(policy_path, out_dir, model_path, settings)
    report["verdict"] = judge(report, criteria)
    write_report(report, out_dir)
    return report
