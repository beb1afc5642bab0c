"""Retargeting speed on one CPU core: IK frames per second for DeepMimic walk, run and spinkick.

    OMP_NUM_THREADS=1 .venv/bin/python scripts/bench_retarget.py [--repeats 3] [--cycles 1]

Pins the process to one core, runs each clip `--repeats` times with the default config and once
more per variant, and prints the median IK frames/s (only the per-frame IK loop is timed: no file
reading, no FK of the finished clip) with each variant's ratio to the default, measured side by
side in this one run. GMR reports 35-70 frames/s for its own IK on desktop CPUs.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")  # before numpy is imported

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import platform  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402

from legged_rl.motion.data import motion_data_dir  # noqa: E402
from legged_rl.motion.human import load_human  # noqa: E402
from legged_rl.motion.retarget import RetargetConfig, mink_version, retarget_arrays  # noqa: E402

CLIPS = ("walk", "run", "spinkick")
VARIANTS = {
    "default": {},
    "floor: feet only": {"floor_constraint": "feet"},
    "no floor constraint": {"floor_constraint": "none"},
    "4 iterations/frame": {"iterations": 4},
}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3, help="runs of the default config per clip")
    parser.add_argument("--cycles", type=int, default=1, help="loop each clip this many times")
    parser.add_argument("--core", type=int, default=0, help="CPU core to pin to")
    args = parser.parse_args()
    root = motion_data_dir()
    if root is None or not (root / "human" / "deepmimic").is_dir():
        print("no motion data folder (set LEGGED_RL_MOTION_DIR)", file=sys.stderr)
        return 2
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {args.core})
    import qpsolvers

    base = RetargetConfig()
    print(
        f"mink {mink_version()}, qpsolvers {qpsolvers.__version__} ({base.solver}), "
        f"python {platform.python_version()}, {platform.processor() or platform.machine()}, one core"
    )
    retarget_arrays(
        load_human(root / "human" / "deepmimic" / "humanoid3d_walk.txt"), frames=(0, 5)
    )  # warm up
    header = (
        f"{'clip':<10} {'frames':>6} {'src fps':>7} {'variant':<22} {'IK frames/s':>11} "
        f"{'iter/frame':>10} {'ratio':>6}"
    )
    print(header)
    print("-" * len(header))
    for name in CLIPS:
        human = load_human(root / "human" / "deepmimic" / f"humanoid3d_{name}.txt", cycles=args.cycles)
        baseline = None
        for variant, changes in VARIANTS.items():
            cfg = dataclasses.replace(base, **changes)
            runs = [
                retarget_arrays(human, config=cfg).report for _ in range(args.repeats if not changes else 1)
            ]
            fps = statistics.median(r["ik_frames_per_s"] for r in runs)
            baseline = baseline or fps
            print(
                f"{name:<10} {human.num_frames:>6} {human.fps:>7g} {variant:<22} {fps:>11.1f} "
                f"{runs[0]['ik_iterations_mean']:>10.1f} {fps / baseline:>6.2f}"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
