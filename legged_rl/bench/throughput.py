"""Throughput, side by side: raw `mujoco.batch` stepping, mujoco.rollout, the native env, the MJX env and PPO.

Every rate is in physics steps per second (env steps x substeps, summed over envs), so the ratios
compare like with like: native/raw is the cost of the env's Python/torch work around the physics,
ppo/native the cost of the policy and the update. `legged-rl bench` prints the table.

Each part of a row (native: raw, rollout ref and env; ppo; mjx) runs in a child process of its own
(`python -m legged_rl.bench.throughput PART ROBOT NUM_ENVS SECONDS`) under a time limit, so a part
that runs out of memory, fails or never finishes (MJX on a CPU can deadlock: docs/benchmarks.md) is
recorded as null with a note ("mjx: timeout after 300 s") and the bench goes on with the next.
"""

from __future__ import annotations

import argparse
import contextlib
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
from mujoco import rollout
from mujoco.batch import Batch

from legged_rl.atomic import atomic_write_json
from legged_rl.compose import compose_config
from legged_rl.config import TrainConfig
from legged_rl.envs.legged_env import LeggedEnv
from legged_rl.errors import UserError, one_line
from legged_rl.train import make_env, rsl_rl_runner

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
    "timed_out",
    "note",
)
ACTION_AMPLITUDE = 0.1  # small random actions: the robots move and some fall, so resets are exercised
ACTION_POOL = 16  # pre-drawn actions, cycled, so drawing them is not timed as env work
# One part of one row: MJX compile + warm-up + measurement, or PPO's warm-up iteration + measurement.
# Ten minutes of nothing was a hang (the MJX-on-CPU deadlock), not a slow configuration.
ROW_TIMEOUT_S = 300.0
PARTS = {  # part: the record keys its child process fills
    "native": ("raw_rollout_sps", "rollout_ref_sps", "native_sps"),
    "ppo": ("ppo_sps", "ppo_iterations"),
    "mjx": ("mjx_sps", "mjx_compile_s"),
}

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
    """`mujoco.batch` alone on the env's compiled model and start state: `step(nstep=substeps)`
    back to back."""
    substeps = env.robot_cfg.decimation
    # A batch of its own (threads = cores), so the env's state and warning counters stay untouched.
    batch = Batch(env.model, env.num_envs, nthread=os.cpu_count() or 1)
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
        runner = rsl_rl_runner(env.cfg, env, log_dir)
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


# ----- the parts, each in a child process -----
def native_part(robot: str, num_envs: int, seconds: float) -> tuple[dict, list[str]]:
    """Raw `mujoco.batch`, mujoco.rollout and the native env, in that order, on one env's model and state."""
    notes: list[str] = []
    env = _attempt("env", notes, lambda: make_env(env_config(robot, num_envs)))
    if env is None:
        return {}, notes
    # Raw loops first: they start from the env's fresh reset state.
    values = {
        "raw_rollout_sps": _attempt("raw", notes, lambda: raw_rollout_sps(env, seconds)),
        "rollout_ref_sps": _attempt("rollout", notes, lambda: rollout_ref_sps(env, seconds)),
        "native_sps": _attempt("native", notes, lambda: env_sps(env, seconds)),
    }
    return values, notes


def ppo_part(robot: str, num_envs: int, seconds: float, min_iterations: int) -> tuple[dict, list[str]]:
    notes: list[str] = []
    env = _attempt("env", notes, lambda: make_env(env_config(robot, num_envs)))
    ppo = None if env is None else _attempt("ppo", notes, lambda: ppo_sps(env, seconds, min_iterations))
    return dict(zip(PARTS["ppo"], ppo or (None, None), strict=True)), notes


def mjx_part(robot: str, num_envs: int, seconds: float) -> tuple[dict, list[str]]:
    """MJX env steps/s after compile, and the backend's compile time."""
    env = make_env(env_config(robot, num_envs, backend="mjx"))
    sps = env_sps(env, seconds)  # its warm-up compiles the step; the reset compiled at construction
    return {"mjx_sps": sps, "mjx_compile_s": env.backend.compile_time_s}, []


def part_command(part: str, robot: str, num_envs: int, seconds: float, ppo_min_iterations: int) -> list[str]:
    """The child process that measures one part of one row and prints it as one JSON line."""
    cmd = [sys.executable, "-m", "legged_rl.bench.throughput", part, robot, str(num_envs), str(seconds)]
    return [*cmd, "--ppo-min-iterations", str(ppo_min_iterations)]


def child_env() -> dict[str, str]:
    """The environment of the parts: torch's OpenMP threads wait passively, as `legged-rl train`
    runs them (legged_rl/cli.py), whoever called the bench; the caller's own setting wins."""
    return {"OMP_WAIT_POLICY": "PASSIVE", **os.environ}


def run_part(
    part: str, robot: str, num_envs: int, seconds: float, timeout_s: float, ppo_min_iterations: int = 1
) -> tuple[dict, list[str], bool]:
    """One part in its child process: (values, notes, timed out). A crash or a hang becomes a note."""
    cmd = part_command(part, robot, num_envs, seconds, ppo_min_iterations)
    empty = dict.fromkeys(PARTS[part])
    try:
        done = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s, env=child_env())
    except subprocess.TimeoutExpired:  # subprocess.run has killed it: a deadlocked child ends too
        return empty, [f"{part}: timeout after {timeout_s:g} s"], True
    if done.returncode != 0:
        return empty, [f"{part}: {_failure(done)}"], False
    try:
        reply = json.loads(done.stdout.strip().splitlines()[-1])
    except (IndexError, json.JSONDecodeError):
        return empty, [f"{part}: no result line in its output"], False
    return {**empty, **reply["values"]}, reply["notes"], False


def _failure(done: subprocess.CompletedProcess) -> str:
    if done.returncode < 0:
        signal = -done.returncode
        return f"killed by signal {signal}" + (" (out of memory?)" if signal == 9 else "")
    lines = [line for line in done.stderr.splitlines() if line.strip()]
    return (lines[-1] if lines else f"exit code {done.returncode}")[:300]


def _attempt(part: str, notes: list[str], fn: Callable[[], T]) -> T | None:
    """fn(), or None with a note: one measurement that cannot run must not stop the others."""
    try:
        return fn()
    except Exception as err:  # MemoryError included
        notes.append(f"{part}: {type(err).__name__}: {one_line(err)}")
        return None


# ----- one row -----
def ratio(numerator: float | None, denominator: float | None) -> float | None:
    if numerator is None or denominator is None or denominator <= 0:
        return None
    return numerator / denominator


def bench_one(
    robot: str,
    num_envs: int,
    seconds: float,
    parts: Sequence[str] = tuple(PARTS),
    ppo_min_iterations: int = 1,
    row_timeout_s: float = ROW_TIMEOUT_S,
) -> dict:
    """One robot x num_envs row: each of `parts` in its own child process, one after the other."""
    cfg = env_config(robot, num_envs)
    record: dict[str, Any] = dict.fromkeys(RECORD_KEYS)
    record.update(robot=robot, task=cfg.task.name, num_envs=num_envs, substeps=cfg.robot.decimation)
    record["threads"] = os.cpu_count()
    notes: list[str] = []
    timed_out: list[str] = []
    for part in parts:
        values, part_notes, timeout = run_part(
            part, robot, num_envs, seconds, row_timeout_s, ppo_min_iterations
        )
        record.update(values)
        notes += part_notes
        timed_out += [part] if timeout else []
    for name, (numerator, denominator) in RATIOS.items():
        record[name] = ratio(record[numerator], record[denominator])
    record["timed_out"] = timed_out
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
        # torch's intra-op pool shares the cores with `mujoco.batch`'s; on a loaded machine this matters.
        "torch_threads": torch.get_num_threads(),
        "omp_wait_policy": child_env()["OMP_WAIT_POLICY"],
        "memory_gib": round(int(memory_kib.split()[0]) / 2**20, 1) if memory_kib else None,
        # Another job on a shared machine shows up here and explains noisy numbers.
        "load_avg_1m": os.getloadavg()[0],
        "platform": platform.platform(),
        "python": platform.python_version(),
        "mujoco": _version("mujoco"),
        "mujoco_mjx": _version("mujoco-mjx"),
        "jax": _version("jax"),
        "torch": _version("torch"),
        "rsl_rl": _version("rsl-rl-lib"),
        "date": datetime.now(UTC).isoformat(timespec="seconds"),
    }


def row_parts(
    num_envs: int, skip_mjx: bool, skip_ppo: bool, mjx_env_counts: Sequence[int] | None
) -> list[str]:
    """Which parts one row measures: native always (every ratio needs it), ppo and mjx unless skipped."""
    parts = ["native"] + ([] if skip_ppo else ["ppo"])
    if not skip_mjx and (mjx_env_counts is None or num_envs in mjx_env_counts):
        parts.append("mjx")
    return parts


def run_benchmark(
    robots: Sequence[str] | None,
    num_envs_list: Sequence[int] | None,
    seconds: float,
    skip_mjx: bool,
    skip_ppo: bool,
    *,
    mjx_env_counts: Sequence[int] | None = None,
    ppo_min_iterations: int = 1,
    row_timeout_s: float = ROW_TIMEOUT_S,
    verbose: bool = False,
) -> dict:
    """Every robot x num_envs row: {"machine": ..., "settings": ..., "results": [records]}.

    `mjx_env_counts` limits MJX to those env counts (rows are added for counts not in
    `num_envs_list`); `row_timeout_s` is the time limit of each part of a row."""
    robots = list(robots or ROBOT_TASKS)
    num_envs_list = list(num_envs_list or DEFAULT_NUM_ENVS)
    if mjx_env_counts:
        num_envs_list = sorted(set(num_envs_list) | set(mjx_env_counts))
    for robot in robots:
        env_config(robot, 1)  # an unknown robot fails now, not after minutes of measuring
    if any(n < 1 for n in num_envs_list) or not seconds > 0:
        raise UserError("--num-envs, --mjx-env-counts and --seconds must be positive")
    if not row_timeout_s > 0:
        raise UserError("--row-timeout must be positive")
    report = {
        "machine": machine_info(),
        "settings": {
            "robots": robots,
            "num_envs": num_envs_list,
            "mjx_env_counts": list(mjx_env_counts) if mjx_env_counts else None,
            "seconds": seconds,
            "skip_mjx": skip_mjx,
            "skip_ppo": skip_ppo,
            "row_timeout_s": row_timeout_s,
            "unit": "physics steps per second (env steps x substeps, summed over envs)",
        },
        "results": [],
    }
    for robot, num_envs in itertools.product(robots, num_envs_list):
        parts = row_parts(num_envs, skip_mjx, skip_ppo, mjx_env_counts)
        record = bench_one(robot, num_envs, seconds, parts, ppo_min_iterations, row_timeout_s)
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


def _cell(record: dict, key: str, fmt: Callable[[Any], str]) -> str:
    """A rate of a part that timed out reads 'timeout', not '-' (skipped or failed)."""
    timed_out = record.get("timed_out") or []
    if record[key] is None and any(key in PARTS[part] for part in timed_out):
        return "timeout"
    return fmt(record[key])


def format_table(report: dict) -> str:
    """Markdown table, one row per robot x num_envs, then the notes of parts that failed or timed out."""
    lines = [
        "| " + " | ".join(title for title, _, _ in TABLE_COLUMNS) + " |",
        "|" + "|".join("---" for _ in TABLE_COLUMNS) + "|",
    ]
    for record in report["results"]:
        lines.append("| " + " | ".join(_cell(record, key, fmt) for _, key, fmt in TABLE_COLUMNS) + " |")
    lines.append("")
    lines.append("Physics steps per second (env steps x substeps); '-' is skipped or failed.")
    for record in report["results"]:
        if record["note"]:
            lines.append(f"- {record['robot']} x {record['num_envs']}: {record['note']}")
    return "\n".join(lines)


def write_json(report: dict, path: Path) -> None:
    """Atomically: a bench cut off while writing leaves the previous file, not half of a new one."""
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_json(path, report)


def main(argv: list[str] | None = None) -> None:
    """A child process of `legged-rl bench`: one part of one row, printed as one JSON line."""
    parser = argparse.ArgumentParser(description="one part of a `legged-rl bench` row (run as a subprocess)")
    parser.add_argument("part", choices=list(PARTS))
    parser.add_argument("robot", choices=list(ROBOT_TASKS))
    parser.add_argument("num_envs", type=int)
    parser.add_argument("seconds", type=float)
    parser.add_argument("--ppo-min-iterations", type=int, default=1)
    args = parser.parse_args(argv)
    if args.part == "native":
        values, notes = native_part(args.robot, args.num_envs, args.seconds)
    elif args.part == "ppo":
        values, notes = ppo_part(args.robot, args.num_envs, args.seconds, args.ppo_min_iterations)
    else:
        values, notes = mjx_part(args.robot, args.num_envs, args.seconds)
    print(json.dumps({"values": values, "notes": notes}, allow_nan=False))


if __name__ == "__main__":
    main()
