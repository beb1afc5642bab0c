"""Same seed, same training: two trainings with one seed and one thread count log the same losses
and rewards to the bit; another seed logs other numbers."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from legged_rl.logging.mcap_log import read_run_scalars, run_segments

# Every test here trains or starts a process: `make test-fast` skips them.
pytestmark = pytest.mark.slow

TRAIN = [
    "num_envs=16",
    "max_iterations=4",
    "algo.num_steps_per_env=16",
    "task.episode_length_s=0.5",  # episodes time out within the run, so rewards are logged
    "backend.num_threads=1",
    "progress=false",
]
# Both curves carry wall-clock numbers (throughput, and steps that are seconds elapsed).
TIMED = ("Perf/",)


def _start(run: Path, seed: int, hash_seed: str) -> subprocess.Popen:
    # One torch thread (OMP_NUM_THREADS) and one physics thread: sums are added in one order. A
    # different hash seed per run catches anything that depends on set or dict-of-str ordering.
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONHASHSEED": hash_seed}
    return subprocess.Popen(
        [sys.executable, "-m", "legged_rl.cli", "train", f"seed={seed}", f"run_dir={run}", *TRAIN],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        env=env,
    )


def _curves(run: Path) -> dict[str, list[tuple[int, float]]]:
    curves = read_run_scalars(run_segments(run))
    return {
        tag: points
        for tag, points in curves.items()
        if not tag.startswith(TIMED) and not tag.endswith("/time")
    }


def test_same_seed_same_training_other_seed_other_training(tmp_path: Path) -> None:
    runs = {"a": (5, "1"), "b": (5, "2"), "other": (6, "1")}
    procs = {name: _start(tmp_path / name, seed, hash_seed) for name, (seed, hash_seed) in runs.items()}
    for name, proc in procs.items():  # run side by side: scheduling must not change the numbers
        output, _ = proc.communicate(timeout=300)
        assert proc.returncode == 0, f"run {name}:\n{output.decode()[-3000:]}"
    a, b, other = (_curves(tmp_path / name) for name in runs)

    for tag in ("Loss/value", "Loss/surrogate", "Loss/entropy", "Train/mean_reward"):
        assert a.get(tag) and other.get(tag), f"{tag} not logged; tags: {sorted(a)}, {sorted(other)}"
    assert sorted(a) == sorted(b)
    for tag in a:
        assert a[tag] == b[tag], f"{tag} differs between two runs of one seed"
    assert a["Loss/value"] != other["Loss/value"], "another seed trained the same: the seed is unused"
    assert a["Train/mean_reward"] != other["Train/mean_reward"]
