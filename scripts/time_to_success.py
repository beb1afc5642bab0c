"""Time-to-success of a training run: export every k-th checkpoint, judge it with the sim2sim success
protocol on the robot's target model, and print training time (collection + learning, from the
run's MCAP log) against the verdict.

    python scripts/time_to_success.py RUN [--every 2] [--json out.json] [--plot curve.png]
    python scripts/time_to_success.py RUN --from-json out.json --plot curve.png   # replot only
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


def plot_curve(run_dir: Path, rows: list[dict], path: Path, criteria: dict) -> None:
    """Training reward and tracking terms against training minutes, with each judged checkpoint's
    sim2sim RMSEs against the success limits."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    scalars = read_run_scalars(run_segments(run_dir))
    seconds = training_seconds(run_dir)

    def minutes(points: list[tuple[int, float]]) -> tuple[list[float], list[float]]:
        kept = [(seconds[it] / 60, v) for it, v in points if it in seconds]
        return [m for m, _ in kept], [v for _, v in kept]

    fig = Figure(figsize=(10, 3.4), dpi=100, layout="constrained")
    FigureCanvasAgg(fig)
    left, mid, right = fig.subplots(1, 3)
    left.plot(*minutes(scalars["Train/mean_reward"]))
    left.set_title("mean episode return", fontsize=9)
    for tag in ("Episode_Reward/track_lin_vel_xy", "Episode_Reward/track_ang_vel_z"):
        mid.plot(*minutes(scalars[tag]), label=tag.split("/")[1])
    mid.set_title("tracking terms (per second)", fontsize=9)
    mid.legend(fontsize=7)
    t = [r["train_s"] / 60 for r in rows]
    right.plot(t, [r["lin_vel_rmse_mps"] for r in rows], "o-", label="lin vel RMSE [m/s]")
    right.plot(t, [r["yaw_rate_rmse_radps"] for r in rows], "s-", label="yaw rate RMSE [rad/s]")
    right.axhline(criteria["max_lin_vel_rmse_mps"], color="C0", linestyle=":")
    right.axhline(criteria["max_yaw_rate_rmse_radps"], color="C1", linestyle=":")
    first = next((r for r in rows if r["success"]), None)
    if first is not None:
        for ax in (left, mid, right):
            ax.axvline(first["train_s"] / 60, color="green", alpha=0.5)
    right.set_title("sim2sim on the target model (dotted: limits)", fontsize=9)
    right.legend(fontsize=7)
    for ax in (left, mid, right):
        ax.set_xlabel("training time [min]", fontsize=8)
        ax.grid(True, alpha=0.3)
        ax.tick_params(labelsize=7)
    fig.savefig(path)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path)
    parser.add_argument("--every", type=int, default=1, help="judge every k-th checkpoint")
    parser.add_argument("--from-iteration", type=int, default=1)
    parser.add_argument("--stop-at-first", action="store_true", help="stop at the first success")
    parser.add_argument("--json", type=Path)
    parser.add_argument("--plot", type=Path, help="write the training curve with the verdicts as PNG")
    parser.add_argument("--from-json", type=Path, help="reuse a previous --json result (no evaluation)")
    args = parser.parse_args()
    if args.from_json:
        saved = json.loads(args.from_json.read_text())
        if args.plot:
            plot_curve(args.run, saved["rows"], args.plot, saved["criteria"])
        return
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
    criteria = report["verdict"]["criteria"] if rows else {}
    if args.json:
        result = {"run": str(args.run), "target": str(target), "criteria": criteria, "rows": rows}
        args.json.write_text(json.dumps(result, indent=2))
    if args.plot and rows:
        plot_curve(args.run, rows, args.plot, criteria)


if __name__ == "__main__":
    main()
