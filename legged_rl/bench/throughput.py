"""Throughput, side by side: raw mjbatch stepping, mujoco.rollout, the native env, the MJX env and PPO.

Every rate is in physics steps per second (env steps x substeps, summed over envs), so the ratios
compare like with like: native/raw is the cost of the env's Python/torch work around the physics,
ppo/native the cost of the policy and the update. `legged-rl bench` prints the table; the MJX part
runs in a subprocess (`python -m legged_rl.bench.throughput mjx ROBOT NUM_ENVS SECONDS`) so that a
configuration too big for the machine's memory or time is recorded as null with a note, not a crash.
"""

from __future__ import annotations

import argparse
import contextlib
import gc
import io
import itertools
import json
import math
import os
import platform
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from datetime import UTC, datetime
from functools import partial
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any, TypeVar

import mujoco
import numpy as np
import torch
from mjbatch import Batch
from mujoco import rollout

from legged_rl.compose import UserError, compose_config, one_line
from legged_rl.config import TrainConfig
from legged_rl.envs.legged_env import LeggedEnv
from legged_rl.train import Runner, make_env, rsl_rl_config

ROBOT_TASKS = {"tiny_quad": "velocity_flat_tiny_quad", "g1_feet": "velocity_flat_g1"}
DEFAULT_NUM_ENVS = (256, 1024, 4096)
DEFAULT_SECONDS = 5.0
THROUGHPUTS = ("raw_rollout_sps", "rollout_ref_sps", "native_sps", "mjx_sps", "ppo_sps")
RATIOS = {  # name: (numerator, denominator)
    "native_ratio": ("native_sps", "raw_rollout_sps"),
    "native_over_mjx": ("native_sps", "mjx_sps"),
    "ppo_ratio": ("ppo_sps", "native_sps"),
}
RECORD_KEYS = (
    "robot",
    "task",
    "num_envs",
    "substeps",
    "threads",
    *THROUGHPUTS,
    "mjx_compile_s",
    *RATIOS,
    "ppo_iterations",
    "note",
)
ACTION_AMPLITUDE = 0.1  # small random actions: the robots move and some fall, so resets are exercised
ACTION_POOL = 16  # pre-drawn actions, cycled, so drawing them is not timed as env work
MJX_TIMEOUT_S = 900.0  # compile + warm-up + measurement of one MJX configuration

T = TypeVar("T")


# ----- timing -----
def timed_loop(fn: Callable[[], object], seconds: float, warmup_calls: int = 2) -> float:
    """Calls of `fn` per second over about `seconds`, after a short warm-up; at least one timed call."""
    # A fixed call count too: the first call may compile (MJX), and the second is then the real warm-up.
    warmup_end = time.perf_counter() + min(1.0, 0.2 * seconds)
    calls = 0
    while calls < warmup_calls or time.perf_counter() < warmup_end:
        fn()
        calls += 1
    calls, start = 0, time.perf_counter()
    while True:
        fn()
        calls += 1
        elapsed = time.perf_counter() - start
        if elapsed >= seconds:
            return calls / elapsed


# ----- the measurements -----
def env_config(robot: str, num_envs: int, backend: str = "native") -> TrainConfig:
    if robot not in ROBOT_TASKS:
        raise UserError(f"unknown robot '{robot}' (available: {', '.join(ROBOT_TASKS)})")
    overrides = [f"task={ROBOT_TASKS[robot]}", f"num_envs={num_envs}", f"backend={backend}", "progress=false"]
    return compose_config(overrides)


def default_ctrl(env: LeggedEnv) -> np.ndarray:
    """(num_envs, nu) PD targets at the default pose: the zero-order-hold control of the raw loops."""
    ctrl = np.zeros((env.num_envs, env.model.nu))
    ctrl[:, env.joints.actuator_ids] = env.default_joint_pos.numpy()
    return ctrl


def raw_rollout_sps(env: LeggedEnv, seconds: float) -> float:
    """mjbatch alone on the env's compiled model and start state: `step(nstep=substeps)` back to back."""
    substeps = env.robot_cfg.decimation
    # A batch of its own (threads = cores), so the env's state and warning counters stay untouched.
    batch = Batch(env.model, env.num_envs, num_threads=os.cpu_count() or 1)
    batch.bind("qpos")[:] = env.qpos.numpy()
    batch.bind("qvel")[:] = env.qvel.numpy()
    batch.bind("ctrl")[:] = default_ctrl(env)
    batch.forward()
    return timed_loop(partial(batch.step, nstep=substeps), seconds) * env.num_envs * substeps


def start_states(env: LeggedEnv, spec: int) -> np.ndarray:
    """(num_envs, nstate) mujoco states of the env's current qpos/qvel."""
    data = mujoco.MjData(env.model)
    states = np.empty((env.num_envs, mujoco.mj_stateSize(env.model, spec)))
    for i in range(env.num_envs):
        data.qpos[:], data.qvel[:] = env.qpos[i].numpy(), env.qvel[i].numpy()
        mujoco.mj_getState(env.model, data, states[i], spec)
    return states


def rollout_ref_sps(env: LeggedEnv, seconds: float) -> float:
    """mujoco.rollout over the same model, envs and thread count, one control step per call."""
    model, n, substeps = env.model, env.num_envs, env.robot_cfg.decimation
    nthread = os.cpu_count() or 1
    initial = start_states(env, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    control = np.ascontiguousarray(np.broadcast_to(default_ctrl(env)[:, None, :], (n, substeps, model.nu)))
    state = np.empty((n, substeps, initial.shape[1]))
    sensordata = np.empty((n, substeps, model.nsensordata))
    models, datas = [model] * n, [mujoco.MjData(model) for _ in range(nthread)]

    with rollout.Rollout(nthread=nthread) as pool:

        def control_step(skip_checks: bool = True) -> None:
            pool.rollout(
                models,
                datas,
                initial,
                control,
                nstep=substeps,
                state=state,
                sensordata=sensordata,
                skip_checks=skip_checks,
            )
            # rollout always starts from `initial`: carry the end state over, as a stepper would.
            initial[:] = state[:, -1]

        control_step(skip_checks=False)  # shapes checked once; a tight caller then skips the checks
        return timed_loop(control_step, seconds) * n * substeps


def env_sps(env: LeggedEnv, seconds: float) -> float:
    """`env.step` with small random actions: physics, observations, rewards, resets."""
    env.reset_all()
    generator = torch.Generator().manual_seed(env.cfg.seed)
    shape = (env.num_envs, env.num_actions)
    pool = [ACTION_AMPLITUDE * (2 * torch.rand(shape, generator=generator) - 1) for _ in range(ACTION_POOL)]
    actions = itertools.cycle(pool)
    return timed_loop(lambda: env.step(next(actions)), seconds) * env.num_envs * env.robot_cfg.decimation


def ppo_sps(env: LeggedEnv, seconds: float, min_iterations: int = 1) -> tuple[float, int]:
    """rsl-rl PPO (collection + update) over iterations after a first warm-up one; also their count."""
    env.reset_all()
    iteration_s: list[float] = []
    # rsl-rl prints network summaries and a block per iteration; the table is what matters here.
    with tempfile.TemporaryDirectory() as log_dir, contextlib.redirect_stdout(io.StringIO()):
        runner = Runner(env, rsl_rl_config(env.cfg), log_dir=log_dir, progress=False)
        log = runner.logger.log

        def timed_log(**kwargs: Any) -> None:
            # The runner's own per-iteration times leave out logging and checkpoint writes.
            iteration_s.append(kwargs["collect_time"] + kwargs["learn_time"])
            log(**kwargs)

        runner.logger.log = timed_log  # type: ignore[method-assign]
        runner.learn(num_learning_iterations=1)
        iterations = max(min_iterations, math.ceil(seconds / iteration_s[-1]))
        iteration_s.clear()
        runner.learn(num_learning_iterations=iterations)
    steps = env.cfg.algo.num_steps_per_env * env.num_envs * env.robot_cfg.decimation
    return len(iteration_s) * steps / sum(iteration_s), len(iteration_s)


def mjx_worker(robot: str, num_envs: int, seconds: float) -> dict:
    """In the subprocess: MJX env steps/s after compile, and the backend's compile time."""
    env = make_env(env_config(robot, num_envs, backend="mjx"))
    sps = env_sps(env, seconds)  # its warm-up compiles the step; the reset compiled at construction
    return {"mjx_sps": sps, "mjx_compile_s": env.backend.compile_time_s}


def mjx_sps(robot: str, num_envs: int, seconds: float, timeout_s: float) -> tuple[dict, str | None]:
    """Run `mjx_worker` in a subprocess: an out-of-memory kill or a timeout becomes a note."""
    cmd = [sys.executable, "-m", "legged_rl.bench.throughput", "mjx", robot, str(num_envs), str(seconds)]
    empty = {"mjx_sps": None, "mjx_compile_s": None}
    try:
        done = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s)
    except subprocess.TimeoutExpired:
        return empty, f"mjx: timed out after {timeout_s:.0f} s"
    if done.returncode != 0:
        return empty, f"mjx: {_failure(done)}"
    return json.loads(done.stdout.strip().splitlines()[-1]), None


def _failure(done: subprocess.CompletedProcess) -> str:
    if done.returncode < 0:
        signal = -done.returncode
        return f"killed by signal {signal}" + (" (out of memory?)" if signal == 9 else "")
    lines = [line for line in done.stderr.splitlines() if line.strip()]
    return (lines[-1] if lines else f"exit code {done.returncode}")[:300]


# ----- one configuration -----
def _attempt(part: str, notes: list[str], fn: Callable[[], T]) -> T | None:
    """fn(), or None with a note: one configuration that cannot run must not stop the others."""
    try:
        return fn()
    except Exception as err:  # MemoryError included
        notes.append(f"{part}: {type(err).__name__}: {one_line(err)}")
        return None


def ratio(numerator: float | None, denominator: float | None) -> float | None:
    if numerator is None or denominator is None or denominator <= 0:
        return None
    return numerator / denominator


def bench_one(
    robot: str,
    num_envs: int,
    seconds: float,
    skip_mjx: bool,
    skip_ppo: bool,
    ppo_min_iterations: int = 1,
    mjx_timeout_s: float = MJX_TIMEOUT_S,
) -> dict:
    cfg = env_config(robot, num_envs)
    record: dict[str, Any] = dict.fromkeys(RECORD_KEYS)
    record.update(robot=robot, task=cfg.task.name, num_envs=num_envs, substeps=cfg.robot.decimation)
    record["threads"] = os.cpu_count()
    notes: list[str] = []
    env = _attempt("env", notes, lambda: make_env(cfg))
    if env is not None:
        # Raw loops first: they start from the env's fresh reset state.
        record["raw_rollout_sps"] = _attempt("raw", notes, lambda: raw_rollout_sps(env, seconds))
        record["rollout_ref_sps"] = _attempt("rollout", notes, lambda: rollout_ref_sps(env, seconds))
        record["native_sps"] = _attempt("native", notes, lambda: env_sps(env, seconds))
        if not skip_ppo:
            ppo = _attempt("ppo", notes, lambda: ppo_sps(env, seconds, ppo_min_iterations))
            record["ppo_sps"], record["ppo_iterations"] = ppo or (None, None)
        del env
        gc.collect()  # free the native envs before the MJX subprocess needs the memory
    if not skip_mjx:
        mjx, note = mjx_sps(robot, num_envs, seconds, mjx_timeout_s)
        record.update(mjx)
        notes += [note] if note else []
    for name, (numerator, denominator) in RATIOS.items():
        record[name] = ratio(record[numerator], record[denominator])
    record["note"] = "; ".join(notes) or None
    return record


# ----- the report -----
def _read_first(path: str, key: str) -> str | None:
    with contextlib.suppress(OSError):
        for line in Path(path).read_text().splitlines():
            name, _, value = line.partition(":")
            if name.strip() == key:
                return value.strip()
    return None


def _version(package: str) -> str | None:
    try:
        return version(package)
    except PackageNotFoundError:
        return None


def machine_info() -> dict:
    memory_kib = _read_first("/proc/meminfo", "MemTotal")
    return {
        "cpu_model": _read_first("/proc/cpuinfo", "model name") or platform.processor(),
        "cores": os.cpu_count(),
        # torch's intra-op pool shares the cores with mjbatch's; on a loaded machine this matters.
        "torch_threads": torch.get_num_threads(),
        "memory_gib": round(int(memory_kib.split()[0]) / 2**20, 1) if memory_kib else None,
        # Another job on a shared machine shows up here and explains noisy numbers.
        "load_avg_1m": os.getloadavg()[0],
        "platform": platform.platform(),
        "python": platform.python_version(),
        "mujoco": _version("mujoco"),
        "mjbatch": _version("mjbatch"),
        "mujoco_mjx": _version("mujoco-mjx"),
        "jax": _version("jax"),
        "torch": _version("torch"),
        "rsl_rl": _version("rsl-rl-lib"),
        "date": datetime.now(UTC).isoformat(timespec="seconds"),
    }


def run_benchmark(
    robots: Sequence[str] | None,
    num_envs_list: Sequence[int] | None,
    seconds: float,
    skip_mjx: bool,
    skip_ppo: bool,
    *,
    ppo_min_iterations: int = 1,
    mjx_timeout_s: float = MJX_TIMEOUT_S,
    verbose: bool = False,
) -> dict:
    """Every robot x num_envs configuration: {"machine": ..., "settings": ..., "results": [records]}."""
    robots = list(robots or ROBOT_TASKS)
    num_envs_list = list(num_envs_list or DEFAULT_NUM_ENVS)
    for robot in robots:
        env_config(robot, 1)  # an unknown robot fails now, not after minutes of measuring
    if any(n < 1 for n in num_envs_list) or not seconds > 0:
        raise UserError("--num-envs and --seconds must be positive")
    report = {
        "machine": machine_info(),
        "settings": {
            "robots": robots,
            "num_envs": num_envs_list,
            "seconds": seconds,
            "skip_mjx": skip_mjx,
            "skip_ppo": skip_ppo,
            "unit": "physics steps per second (env steps x substeps, summed over envs)",
        },
        "results": [],
    }
    for robot, num_envs in itertools.product(robots, num_envs_list):
        record = bench_one(robot, num_envs, seconds, skip_mjx, skip_ppo, ppo_min_iterations, mjx_timeout_s)
        report["results"].append(record)
        if verbose:
            print(f"bench: {robot} x {num_envs} done", file=sys.stderr, flush=True)
    return report


def _rate(value: float | None) -> str:
    if value is None:
        return "-"
    for scale, suffix in ((1e6, "M"), (1e3, "k")):
        if value >= scale:
            return f"{value / scale:.3g}{suffix}"
    return f"{value:.3g}"


def _plain(value: float | None) -> str:
    return "-" if value is None else f"{value:.3g}"


TABLE_COLUMNS: list[tuple[str, str, Callable[[Any], str]]] = [
    ("robot", "robot", str),
    ("num_envs", "num_envs", str),
    ("raw", "raw_rollout_sps", _rate),
    ("rollout ref", "rollout_ref_sps", _rate),
    ("native", "native_sps", _rate),
    ("native/raw", "native_ratio", _plain),
    ("mjx", "mjx_sps", _rate),
    ("compile s", "mjx_compile_s", _plain),
    ("native/mjx", "native_over_mjx", _plain),
    ("ppo", "ppo_sps", _rate),
    ("ppo/native", "ppo_ratio", _plain),
]


def format_table(report: dict) -> str:
    """Markdown table, one row per robot x num_envs, then the notes of configurations that failed."""
    lines = [
        "| " + " | ".join(title for title, _, _ in TABLE_COLUMNS) + " |",
        "|" + "|".join("---" for _ in TABLE_COLUMNS) + "|",
    ]
    for record in report["results"]:
        lines.append("| " + " | ".join(fmt(record[key]) for _, key, fmt in TABLE_COLUMNS) + " |")
    lines.append("")
    lines.append("Physics steps per second (env steps x substeps); '-' is skipped or failed.")
    for record in report["results"]:
        if record["note"]:
            lines.append(f"- {record['robot']} x {record['num_envs']}: {record['note']}")
    return "\n".join(lines)


def write_json(report: dict, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(report, indent=2, allow_nan=False) + "\n")


def main(argv: list[str] | None = None) -> None:
    """The MJX subprocess: prints one JSON line with mjx_sps and mjx_compile_s."""
    parser = argparse.ArgumentParser(description="MJX part of `legged-rl bench` (run as a subprocess)")
    parser.add_argument("part", choices=["mjx"])
    parser.add_argument("robot", choices=list(ROBOT_TASKS))
    parser.add_argument("num_envs", type=int)
    parser.add_argument("seconds", type=float)
    args = parser.parse_args(argv)
    print(json.dumps(mjx_worker(args.robot, args.num_envs, args.seconds)))


if __name__ == "__main__":
    main()
