"""Time-to-success of a training run: export every k-th checkpoint, judge it with the sim2sim success
protocol on the robot's target model, and print training time (collection + learning, from the
run's MCAP log) against the verdict.

    python scripts/time_to_success.py runs/velocity_flat_quadruped/<stamp> [--every 2] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import re
from pathlib import Path

from legged_rl.eval.sim2sim import load_policy
from legged_rl.eval.success import sim2sim_success
from legged_rl.export.onnx_export import export_run
from legged_rl.logging.mcap_log import read_run_scalars, run_segments
from legged_rl.sim.model import resolve_asset


def training_seconds(run_dir: Path) -> dict[int, float]:
    """Cumulative collection + learning time after each iteration."""
    scalars = read_run_scalars(run_segments(run_dir))
    per_iteration: dict[int, float] = {}
    for tag in ("Perf/collection_time", "Perf/learning_time"):
        for it, seconds in scalars.get(tag, []):
            per_iteration[it] = per_iteration.get(it, 0.0) + seconds
    total, cumulative = 0.0, {}
    for it in sorted(per_iteration):
        total += per_iteration[it]
        cumulative[it] = total
    return cumulative


def checkpoints(run_dir: Path) -> list[tuple[int, Path]]:
    found = [
        (int(m.group(1)), p)
        for p in run_dir.glob("model_*.pt")
        if (m := re.fullmatch(r"model_(\d+)\.pt", p.name))
    ]
    return sorted(found)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path)
    parser.add_argument("--every", type=int, default=1, help="judge every k-th checkpoint")
    parser.add_argument("--from-iteration", type=int, default=1)
    parser.add_argument("--stop-at-first", action="store_true", help="stop at the first success")
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    seconds = training_seconds(args.run)
    rows = []
    selected = [c for c in checkpoints(args.run) if c[0] >= args.from_iteration][:: args.every]
    (args.run / "checkpoint_eval").mkdir(exist_ok=True)
    for iteration, checkpoint in selected:
        onnx = export_run(args.run, args.run / "checkpoint_eval" / f"policy_{iteration}.onnx", checkpoint)
        contract = load_policy(onnx)[1]
        target = resolve_asset(contract.target_model or contract.default_model)
        report = sim2sim_success(onnx, args.run / "checkpoint_eval" / f"eval_{iteration}", target)
        v = report["verdict"]
        row = {
            "iteration": iteration,
            "train_s": seconds.get(iteration - 1, float("nan")),
            "success": v["success"],
            "falls": v["falls"],
            "lin_vel_rmse_mps": v["lin_vel_rmse_mps"],
            "yaw_rate_rmse_radps": v["yaw_rate_rmse_radps"],
        }
        rows.append(row)
        verdict = "PASS" if v["success"] else "fail"
        print(
            f"it {iteration:5d}  train {row['train_s'] / 60:6.1f} min  {verdict}"
            f"  falls {v['falls']}/{v['episodes']}"
            f"  lin {v['lin_vel_rmse_mps']:.3f}  yaw {v['yaw_rate_rmse_radps']:.3f}",
            flush=True,
        )
        if args.stop_at_first and v["success"]:
            break
    if args.json:
        args.json.write_text(
            json.dumps({"run": str(args.run), "target": str(target), "rows": rows}, indent=2)
        )


if __name__ == "__main__":
    main()
