"""Where a PPO iteration's time goes: physics, the env's observations/rewards/resets, policy
inference, the rollout storage, the returns and the update, measured inside the trainer's own loop.

    python -m legged_rl.bench.iteration task=velocity_flat_quadruped num_envs=1024 [--iterations 4]

Each piece is timed by wrapping the method that does it (the backend's `step`, the env's `step`,
PPO's `act`, `process_env_step`, `compute_returns` and `update`) on a live runner, so the split adds
up to the iteration the trainer logs. The first iteration is a warm-up and is not counted.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import io
import json
import tempfile
import time
from collections.abc import Callable
from typing import Any

from legged_rl.compose import compose_config
from legged_rl.train import make_env, rsl_rl_runner

PIECES = ("physics", "env_other", "inference", "storage", "returns", "update")
"""The split, in order; `env_other` is env.step less its physics (observations, rewards, resets)."""


class _Clock:
    """Seconds spent in wrapped calls, summed per piece."""

    def __init__(self) -> None:
        self.reset()

    def wrap(self, owner: Any, method: str, piece: str | None) -> None:
        inner = getattr(owner, method)

        @functools.wraps(inner)
        def timed(*args, **kwargs):
            start = time.perf_counter()
            try:
                return inner(*args, **kwargs)
            finally:
                elapsed = time.perf_counter() - start
                if piece is None:
                    self.env_step_s += elapsed
                else:
                    self.seconds[piece] += elapsed

        setattr(owner, method, timed)

    def reset(self) -> None:
        self.seconds = dict.fromkeys(PIECES, 0.0)
        self.env_step_s = 0.0

    def split(self) -> dict[str, float]:
        out = dict(self.seconds)
        out["env_other"] = self.env_step_s - out["physics"]
        return out


def profile(overrides: list[str], iterations: int) -> dict:
    """Mean seconds per iteration of each piece, the logged iteration time, and the run's shape."""
    cfg = compose_config([*overrides, "progress=false"])
    env = make_env(cfg)
    clock = _Clock()
    iteration_s: list[float] = []
    with tempfile.TemporaryDirectory() as log_dir, contextlib.redirect_stdout(io.StringIO()):
        runner = rsl_rl_runner(cfg, env, log_dir)
        clock.wrap(env.backend, "step", "physics")
        clock.wrap(env, "step", None)
        alg = runner.alg
        clock.wrap(alg, "act", "inference")
        clock.wrap(alg, "process_env_step", "storage")
        clock.wrap(alg, "compute_returns", "returns")
        clock.wrap(alg, "update", "update")
        log: Callable[..., None] = runner.logger.log

        def timed_log(**kwargs: Any) -> None:
            iteration_s.append(kwargs["collect_time"] + kwargs["learn_time"])
            log(**kwargs)

        runner.logger.log = timed_log  # type: ignore[method-assign]
        runner.learn(num_learning_iterations=1)  # warm-up
        clock.reset()
        iteration_s.clear()
        runner.learn(num_learning_iterations=iterations)
    per_iteration = {k: v / iterations for k, v in clock.split().items()}
    total = sum(iteration_s) / iterations
    per_iteration["other"] = total - sum(per_iteration.values())  # logging, the runner's loop
    steps = cfg.algo.num_steps_per_env * env.num_envs
    return {
        "task": cfg.task.name,
        "num_envs": env.num_envs,
        "env_steps_per_iteration": steps,
        "iteration_s": total,
        "env_steps_per_s": steps / total,
        "seconds": per_iteration,
    }


def format_row(result: dict) -> str:
    s, total = result["seconds"], result["iteration_s"]
    cells = [f"{s[k]:.2f} ({100 * s[k] / total:.0f} %)" for k in (*PIECES, "other")]
    return f"| {result['task']} | {result['num_envs']} | " + " | ".join(cells) + f" | {total:.2f} |"


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description="time the pieces of a PPO iteration")
    parser.add_argument("overrides", nargs="*", help="config overrides, e.g. task=velocity_flat_g1_legs")
    parser.add_argument("--iterations", type=int, default=3)
    parser.add_argument("--json", action="store_true", help="print the result as one JSON line")
    args = parser.parse_args(argv)
    result = profile(args.overrides, args.iterations)
    print(json.dumps(result) if args.json else format_row(result))


if __name__ == "__main__":
    main()
