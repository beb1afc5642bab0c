"""How throughput grows with CPU cores: native env steps/s and end-to-end PPO steps/s per thread count.

Each (task, threads) point runs in its own process, with the physics backend's threads and torch's
threads both set to that count, on a fixed problem (the same env count at every point: strong
scaling). Rows are appended to the JSON as they finish, so a cut-off run keeps what it measured.

    python scripts/bench_scaling.py --threads 1 2 4 8 16 --num-envs 1024 --json scaling.json
    python scripts/bench_scaling.py --plot scaling.json --out scaling.png
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

TASKS = ("velocity_flat_quadruped", "velocity_flat_g1_legs")


def measure(task: str, num_envs: int, threads: int, seconds: float) -> dict:
    """In the child process: one point. Imports here so the thread settings come first."""
    import torch

    torch.set_num_threads(threads)
    from legged_rl.bench.throughput import env_sps, ppo_sps
    from legged_rl.compose import compose_config
    from legged_rl.train import make_env

    cfg = compose_config(
        [f"task={task}", f"num_envs={num_envs}", f"backend.num_threads={threads}", "progress=false"]
    )
    env = make_env(cfg)
    substeps = cfg.robot.decimation
    native = env_sps(env, seconds) / substeps  # env (control) steps/s
    ppo, iterations = ppo_sps(env, seconds, min_iterations=1)
    return {
        "task": task,
        "num_envs": num_envs,
        "threads": threads,
        "native_env_sps": native,
        "ppo_env_sps": ppo / substeps,
        "ppo_over_native": ppo / substeps / native,
        "ppo_iterations": iterations,
    }


def run_point(task: str, num_envs: int, threads: int, seconds: float, timeout_s: float) -> dict:
    cmd = [sys.executable, __file__, "--child", task, str(num_envs), str(threads), str(seconds)]
    env = {**os.environ, "OMP_NUM_THREADS": str(threads), "MKL_NUM_THREADS": str(threads)}
    env.setdefault("OMP_WAIT_POLICY", "PASSIVE")  # as the CLI sets it: idle torch threads must not spin
    point = {"task": task, "num_envs": num_envs, "threads": threads}
    start = time.perf_counter()
    try:
        done = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s, env=env)
    except subprocess.TimeoutExpired:
        return {**point, "note": f"timeout after {timeout_s:.0f} s"}
    if done.returncode != 0:
        tail = (done.stderr.strip().splitlines() or ["no output"])[-1]
        return {**point, "note": f"failed: {tail}"}
    row = json.loads(done.stdout.strip().splitlines()[-1])
    row["wall_s"] = time.perf_counter() - start
    return row


def plot(path: Path, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    report = json.loads(path.read_text())
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for task in dict.fromkeys(r["task"] for r in report["rows"]):
        rows = [r for r in report["rows"] if r["task"] == task and "native_env_sps" in r]
        threads = [r["threads"] for r in rows]
        ax.plot(threads, [r["native_env_sps"] for r in rows], "o-", label=f"{task}: env")
        ax.plot(threads, [r["ppo_env_sps"] for r in rows], "s--", label=f"{task}: PPO end to end")
    ax.set_xscale("log", base=2)
    ax.set_yscale("log")
    ax.set_xlabel("CPU threads (physics and torch)")
    ax.set_ylabel("env steps/s")
    ax.set_title(f"{report['num_envs']} envs, {report['machine']}", fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out, dpi=120)


def main() -> None:
    if len(sys.argv) > 1 and sys.argv[1] == "--child":
        task, num_envs, threads, seconds = sys.argv[2], int(sys.argv[3]), int(sys.argv[4]), float(sys.argv[5])
        print(json.dumps(measure(task, num_envs, threads, seconds)))
        return
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", nargs="+", default=list(TASKS))
    parser.add_argument("--threads", nargs="+", type=int, default=[1, 2, 4, 8, 16])
    parser.add_argument("--num-envs", type=int, default=1024)
    parser.add_argument("--seconds", type=float, default=4.0)
    parser.add_argument("--timeout-s", type=float, default=240.0)
    parser.add_argument("--json", type=Path, default=Path("scaling.json"))
    parser.add_argument("--machine", default=f"{platform.node()} ({os.cpu_count()} cores)")
    parser.add_argument("--plot", type=Path, help="plot an existing JSON instead of measuring")
    parser.add_argument("--out", type=Path, default=Path("scaling.png"))
    args = parser.parse_args()
    if args.plot:
        plot(args.plot, args.out)
        return
    report = {"machine": args.machine, "num_envs": args.num_envs, "rows": []}
    for task in args.tasks:
        for threads in args.threads:
            row = run_point(task, args.num_envs, threads, args.seconds, args.timeout_s)
            report["rows"].append(row)
            args.json.write_text(json.dumps(report, indent=2) + "\n")
            print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()
