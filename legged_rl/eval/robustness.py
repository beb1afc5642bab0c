"""The success protocol under what a deployment changes: `legged-rl eval --robustness`.

The nominal protocol, then the same seeded episodes under each setting of a standard set (a finer
physics step, lower and higher friction, a payload, weaker PD gains, one step of action latency),
each in its own folder with its own report; `robustness_report.json` has one row per setting.
Velocity policies only, like the success protocol.
"""

from __future__ import annotations

from pathlib import Path

from legged_rl.eval.perturbation import Perturbation, standard_payload_kg
from legged_rl.eval.robot import Robot
from legged_rl.eval.sim2sim import (
    check_out_dir,
    check_seed,
    load_policy,
    make_out_dir,
    report_name,
    write_report,
)
from legged_rl.eval.success import sim2sim_success


def standard_settings(payload_kg: float) -> dict[str, Perturbation]:
    """The nominal robot and the standard set, by name; `payload_kg` is the robot's own
    (`standard_payload_kg`: 10 % of its mass)."""
    return {
        "nominal": Perturbation(),
        "physics_dt_0.001": Perturbation(physics_dt_s=0.001),
        "friction_0.5x": Perturbation(friction_scale=0.5),
        "friction_1.5x": Perturbation(friction_scale=1.5),
        f"payload_{payload_kg:g}kg": Perturbation(payload_kg=payload_kg),
        "kp_kd_0.8x": Perturbation(kp_scale=0.8),
        "latency_1_step": Perturbation(latency_steps=1),
    }


def robustness(policy: Path, out_dir: Path, model_path: str | Path | None = None, seed: int = 0) -> dict:
    """Run the success protocol under every standard setting; write and return the robustness report."""
    check_seed(seed)
    check_out_dir(out_dir)
    contract = load_policy(Path(policy))[1]
    payload = standard_payload_kg(Robot(contract, model_path).model)
    rows = []
    for name, perturbation in standard_settings(payload).items():
        folder = out_dir / name
        report = sim2sim_success(policy, folder, model_path, seed=seed, perturbation=perturbation)
        rows.append(_row(name, perturbation, report, out_dir))
    summary = {
        "policy": report_name(policy, out_dir),
        "model": report["model"],
        "seed": seed,
        "criteria": report["verdict"]["criteria"],
        "settings": rows,
    }
    make_out_dir(out_dir)
    write_report(summary, out_dir, name="robustness_report.json")
    return summary


def _row(name: str, perturbation: Perturbation, report: dict, out_dir: Path) -> dict:
    verdict = report["verdict"]
    return {
        "name": name,
        "settings": perturbation.as_dict(),
        "success": verdict["success"],
        "falls": verdict["falls"],
        "episodes": verdict["episodes"],
        "lin_vel_rmse_mps": verdict["lin_vel_rmse_mps"],
        "yaw_rate_rmse_radps": verdict["yaw_rate_rmse_radps"],
        "report": report_name(out_dir / name / "report.json", out_dir),
    }


def format_table(summary: dict) -> str:
    """One line per setting: verdict, falls, and both RMSEs."""
    lines = [f"{'setting':18s} verdict falls  lin RMSE m/s  yaw RMSE rad/s"]
    for row in summary["settings"]:
        verdict = "PASS" if row["success"] else "FAIL"
        falls = f"{row['falls']}/{row['episodes']}"
        lines.append(
            f"{row['name']:18s} {verdict:7s} {falls:5s}  {row['lin_vel_rmse_mps']:12.3f}  "
            f"{row['yaw_rate_rmse_radps']:14.3f}"
        )
    return "\n".join(lines)
