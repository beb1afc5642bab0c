"""Stepping-stones success against stone side and gap, per policy, and under a worse map (issue 25).

    python scripts/stones_sweep.py attention=A/policy.onnx mlp=M/policy.onnx blind=B/policy.onnx \
        --sides 0.3 0.25 0.2 0.15 0.125 --gaps 0.1 0.15 --episodes 5 --out OUT [--robustness]

Each cell is `--episodes` seeded walks (seed = episode index: the stones' height noise and the start)
along a course of `--tiles` tiles whose stones all have that side and gap (`course_terrain`), on each
policy's own target model with the evaluator's ray casting; a walk succeeds when it reaches the end
without a fall or a step off (`crossed` in the track report). `--robustness` adds, at `--target`
(side, gap), walks with the map's noise, dropout and drift raised past training's (map policies
only). Writes OUT/stones.json, OUT/stones.md and OUT/stones.png.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import sys
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from legged_rl.errors import UserError  # noqa: E402
from legged_rl.eval.policy import load_policy  # noqa: E402
from legged_rl.eval.track import (  # noqa: E402
    TrackSettings,
    course_terrain,
    physical_difficulty,
    track_config,
    walk_track,
)

MAP_ERRORS = [
    {"map_noise_m": 0.03},
    {"map_noise_m": 0.05},
    {"map_dropout": 0.1},
    {"map_dropout": 0.3},
    {"map_drift_m": 0.05},
    {"map_drift_m": 0.1},
]
"""Past training's (task attention_quadruped: noise 1 cm, dropout 2 %, drift 2 cm across, 2 cm up)."""


def success_rate(policy: Path, side: float, gap: float, args: argparse.Namespace, errors: dict) -> dict:
    walks, settings = [], None
    for seed in range(args.episodes):
        settings = TrackSettings(
            types=["stepping_stones"],
            num_tiles=args.tiles,
            tile_size_m=args.tile_size,
            speed_mps=args.speed,
            seed=seed,
            difficulty_range=(0.0, 0.0),
            terrain=course_terrain(side, gap),
            **errors,
        )
        walks.append(walk_track(policy, None, "stepping_stones", settings))
    built = physical_difficulty(track_config("stepping_stones", settings), "stepping_stones", 0.0)
    return {
        "stone_side_m": side,
        "stone_gap_m": gap,
        "built": built,
        **errors,
        "success": sum(w["crossed"] for w in walks) / len(walks),
        "distance_m": [round(w["distance_m"], 3) for w in walks],
        "outcomes": [w["outcome"] for w in walks],
    }


def has_map(policy: Path) -> bool:
    return bool(load_policy(policy)[1].height_map)


def markdown(results: dict, sides: list[float], gaps: list[float]) -> str:
    lines = ["| policy | gap \\ side | " + " | ".join(f"{s * 100:g} cm" for s in sides) + " |"]
    lines.append("|---|---|" + "---|" * len(sides))
    for name, result in results.items():
        for gap in gaps:
            cells = {(c["stone_side_m"], c["stone_gap_m"]): c["success"] for c in result["grid"]}
            row = " | ".join(f"{cells[(s, gap)]:.2f}" for s in sides)
            lines.append(f"| {name} | {gap * 100:g} cm | {row} |")
    robust = {n: r["robustness"] for n, r in results.items() if r.get("robustness")}
    if robust:
        lines += ["", "| policy | map errors at the target stones | success |", "|---|---|---|"]
        for name, rows in robust.items():
            for row in rows:
                errors = ", ".join(f"{k} {v:g}" for k, v in row.items() if k.startswith("map_")) or "none"
                lines.append(f"| {name} | {errors} | {row['success']:.2f} |")
    return "\n".join(lines) + "\n"


def plot(results: dict, sides: list[float], gaps: list[float], path: Path) -> None:
    fig, axes = plt.subplots(1, len(gaps), figsize=(4.5 * len(gaps), 3.5), squeeze=False)
    for ax, gap in zip(axes[0], gaps, strict=True):
        for name, result in results.items():
            cells = {(c["stone_side_m"], c["stone_gap_m"]): c["success"] for c in result["grid"]}
            ax.plot([s * 100 for s in sides], [cells[(s, gap)] for s in sides], marker="o", label=name)
        ax.set(title=f"gap {gap * 100:g} cm", xlabel="stone side, cm", ylabel="success", ylim=(-0.05, 1.05))
        ax.invert_xaxis()
        ax.grid(alpha=0.3)
    axes[0][0].legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("policies", nargs="+", metavar="NAME=POLICY", help="a name and its exported policy.onnx")
    p.add_argument("--sides", type=float, nargs="+", default=[0.3, 0.25, 0.2, 0.15, 0.125])
    p.add_argument("--gaps", type=float, nargs="+", default=[0.1, 0.15])
    p.add_argument("--episodes", type=int, default=5)
    p.add_argument("--tiles", type=int, default=2, help="tiles of stones per course")
    p.add_argument(
        "--tile-size", type=float, default=4.0, help="m; each tile has a 1 m platform at its centre"
    )
    p.add_argument("--speed", type=float, default=0.5, help="forward speed command, m/s")
    p.add_argument("--robustness", action="store_true", help="also walk the target stones with a worse map")
    p.add_argument("--target", type=float, nargs=2, default=[0.2, 0.15], metavar=("SIDE", "GAP"))
    p.add_argument("--jobs", type=int, default=1, help="walks run side by side in this many processes")
    p.add_argument("--out", type=Path, required=True)
    args = p.parse_args(argv)
    try:
        policies = {}
        for item in args.policies:
            name, sep, path = item.partition("=")
            if not (sep and name and Path(path).is_file()):
                raise UserError(f"'{item}' is not NAME=POLICY with POLICY an exported policy file")
            policies[name] = Path(path)
        # Every (policy, cell, map errors) is one job: `--jobs` processes walk them side by side.
        jobs = []
        for name, policy in policies.items():
            jobs += [(name, "grid", policy, s, g, {}) for g in args.gaps for s in args.sides]
            if args.robustness and has_map(policy):
                side, gap = args.target
                jobs += [(name, "robustness", policy, side, gap, e) for e in [{}, *MAP_ERRORS]]
        start = time.perf_counter()
        calls = [(*job[2:5], args, job[5]) for job in jobs]
        if args.jobs > 1:
            with multiprocessing.get_context("spawn").Pool(args.jobs) as pool:
                cells = pool.starmap(success_rate, calls)
        else:
            cells = [success_rate(*call) for call in calls]
        results = {name: {"policy": str(policy), "grid": []} for name, policy in policies.items()}
        for (name, table, *_), cell in zip(jobs, cells, strict=True):
            results[name].setdefault(table, []).append(cell)
        for name, result in results.items():
            print(f"{name}: {[c['success'] for c in result['grid']]}", flush=True)
        results_seconds = round(time.perf_counter() - start, 1)
    except UserError as err:
        print(f"stones_sweep: {err}", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    settings = {k: v for k, v in vars(args).items() if k not in ("policies", "out")}
    report = {"settings": settings, "eval_seconds": results_seconds, "policies": results}
    (args.out / "stones.json").write_text(json.dumps(report, indent=1))
    (args.out / "stones.md").write_text(markdown(results, args.sides, args.gaps))
    plot(results, args.sides, args.gaps, args.out / "stones.png")
    print((args.out / "stones.md").read_text())
    return 0


if __name__ == "__main__":
    sys.exit(main())
