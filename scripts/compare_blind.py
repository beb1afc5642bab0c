"""Blind robust walking, compared: each policy walks the same seeded rough-terrain tracks (bumps,
slopes, stairs up and down) with base-velocity kicks, in the sim2sim evaluator on the target model.

    python scripts/compare_blind.py ppo=runs/a/policy.onnx dreamwaq=runs/b/policy.onnx ... \
        --model assets/robots/quadruped/quadruped_hw.xml --seeds 10 --jobs 2 --out docs/blind_comparison

Per policy: fall rate over all walks, the furthest difficulty passed per terrain type (mean over
seeds; a walk that passed no tile counts 0), linear-velocity tracking RMSE, and where the policy
estimates its base velocity (DreamWaq) that estimate's RMSE against the simulator, next to the RMSE
of always guessing zero. Writes <out>.json, <out>.md and <out>.png: per terrain type, the fraction
of walks that crossed the tile of each difficulty, one line per policy.
"""

from __future__ import annotations

import argparse
import contextlib
import json
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from legged_rl.eval.sim2sim import load_policy
from legged_rl.eval.track import TrackSettings, physical_difficulty, walk_track
from legged_rl.logging.plot import save_figure
from legged_rl.sim.model import resolve_asset
from legged_rl.terrain import TerrainConfig

TYPES = ["rough", "slope_up", "slope_down", "stairs_up", "stairs_down"]


def compare(
    policies: dict[str, Path], model: Path | None, seeds: int, settings: TrackSettings, jobs: int = 1
) -> dict:
    """Every policy on every (seed, terrain type) track; `jobs` walks run in parallel processes (the
    walks are deterministic, so the results do not depend on it)."""
    walks = []
    for name, policy in policies.items():
        contract = load_policy(policy)[1]
        # No target model in the contract: the evaluator falls back to the training model.
        target = model or (resolve_asset(contract.target_model) if contract.target_model else None)
        for seed in range(seeds):
            per_seed = TrackSettings(**{**settings.__dict__, "seed": seed})
            walks += [(name, (policy, target, kind, per_seed)) for kind in settings.types]
    with ProcessPoolExecutor(jobs) if jobs > 1 else contextlib.nullcontext() as pool:
        done = (pool.map if pool else map)(_walk, [args for _, args in walks])
        by_policy: dict[str, list[dict]] = {name: [] for name in policies}
        for (name, _), walk in zip(walks, done, strict=True):
            by_policy[name].append(walk)
    results = {}
    for name, policy in policies.items():
        results[name] = summarise(by_policy[name], settings.types)
        # Its run folder and file name only: a committed report must not carry the machine's paths.
        results[name]["policy"] = "/".join(Path(policy).parts[-2:])
        print(name, json.dumps({k: v for k, v in results[name].items() if k != "walks"}))
    return results


def _walk(args: tuple[Path, Path, str, TrackSettings]) -> dict:
    return walk_track(*args)


def summarise(walks: list[dict], types: list[str]) -> dict:
    def mean(values: list[float]) -> float | None:
        return float(np.mean(values)) if values else None

    estimates = [w["estimate_rmse"] for w in walks if "estimate_rmse" in w]
    return {
        "fall_rate": mean([w["outcome"] == "fell" for w in walks]),
        "difficulty_passed": {
            kind: mean([w["difficulty_passed"] or 0.0 for w in walks if w["terrain"] == kind])
            for kind in types
        },
        "lin_vel_rmse_mps": mean([w["lin_vel_rmse_mps"] for w in walks]),
        "estimate_rmse_mps": mean(estimates),
        "estimate_zero_predictor_rmse_mps": mean(
            [w["estimate_zero_predictor_rmse"] for w in walks if "estimate_zero_predictor_rmse" in w]
        ),
        "walks": walks,
    }


def tile_difficulties(settings: TrackSettings) -> list[float]:
    return list(np.linspace(0.0, 1.0, settings.num_tiles))


def pass_curve(walks: list[dict], kind: str, difficulties: list[float]) -> list[float]:
    """Fraction of the `kind` walks that crossed the tile of each difficulty (a walk that never left
    its first tile crossed none)."""
    passed = [w["difficulty_passed"] for w in walks if w["terrain"] == kind]
    return [float(np.mean([p is not None and p >= d - 1e-9 for p in passed])) for d in difficulties]


def plot_pass_curves(results: dict, settings: TrackSettings, path: Path) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    difficulties = tile_difficulties(settings)
    terrain = TerrainConfig(kind="grid")  # the track's difficulty ranges, for the axis labels
    fig = Figure(figsize=(3.2 * len(settings.types), 3.0), dpi=100, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, len(settings.types), squeeze=False)[0]
    for ax, kind in zip(axes, settings.types, strict=True):
        for name, r in results.items():
            ax.plot(difficulties, pass_curve(r["walks"], kind, difficulties), marker="o", label=name)
        unit, value = next(iter(physical_difficulty(terrain, kind, 1.0).items()))
        ax.set_title(f"{kind} (1.0 = {value:.3g} {unit.rsplit('_', 1)[-1]})", fontsize=9)
        ax.set_xlabel("tile difficulty", fontsize=8)
        ax.set_ylim(-0.05, 1.05)
        ax.grid(True, alpha=0.3)
        ax.tick_params(labelsize=7)
    axes[0].set_ylabel("fraction of walks past it", fontsize=8)
    axes[0].legend(fontsize=7)
    save_figure(fig, path)


def markdown(results: dict, types: list[str]) -> str:
    head = ["policy", "fall rate", *[f"{t} passed" for t in types], "lin RMSE m/s", "v̂ RMSE m/s (zero guess)"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for name, r in results.items():
        est = "—"
        if r["estimate_rmse_mps"] is not None:
            est = f"{r['estimate_rmse_mps']:.3f} ({r['estimate_zero_predictor_rmse_mps']:.3f})"
        cells = [
            name,
            f"{r['fall_rate']:.2f}",
            *[f"{r['difficulty_passed'][t]:.2f}" for t in types],
            f"{r['lin_vel_rmse_mps']:.3f}",
            est,
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("policies", nargs="+", help="name=path/to/policy.onnx")
    parser.add_argument("--model", help="target MJCF (default: each policy's own target model)")
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--push-interval", type=float, default=3.0, help="seconds between kicks")
    parser.add_argument("--push-speed", type=float, default=0.5, help="m/s per kick")
    parser.add_argument("--speed", type=float, default=0.5, help="forward command, m/s")
    parser.add_argument("--jobs", type=int, default=1, help="walks run in parallel processes")
    parser.add_argument("--out", default="blind_comparison", help="output path without suffix")
    args = parser.parse_args()
    policies = dict(p.split("=", 1) for p in args.policies)
    settings = TrackSettings(
        types=TYPES, speed_mps=args.speed, push_interval_s=args.push_interval, push_speed_mps=args.push_speed
    )
    model = resolve_asset(args.model) if args.model else None
    results = compare({k: Path(v) for k, v in policies.items()}, model, args.seeds, settings, args.jobs)
    out = Path(args.out)
    out.with_suffix(".json").write_text(
        json.dumps({"settings": settings.__dict__, "results": results}, indent=1)
    )
    out.with_suffix(".md").write_text(markdown(results, TYPES))
    plot_pass_curves(results, settings, out.with_suffix(".png"))
    print(markdown(results, TYPES))


if __name__ == "__main__":
    main()
