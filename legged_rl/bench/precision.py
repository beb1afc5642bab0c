"""PPO's update in float32 against bfloat16 autocast (`algo.mixed_precision`), on one stored rollout
of a live runner: the time each takes, and the precision bfloat16 costs.

    python -m legged_rl.bench.precision task=tracking_g1_universal_teacher num_envs=256 [--repeats 3]

One rollout is collected; the update then runs `repeats` times in each precision, alternating, each
from the same weights, optimiser state and learning rate (restored between runs), so the ratio
compares like with like, on one machine in one run. Precision: on the stored observations, the
log-probability of the stored actions and the value as autocast computes them against float32
(mean and largest absolute difference). A log-probability off by d reads as a PPO ratio of e^d
where it should be 1; PPO clips the ratio at 1 ± clip_param (0.2).
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import io
import json
import tempfile
import time
from typing import Any

import torch

from legged_rl.compose import compose_config
from legged_rl.train import make_env, rsl_rl_runner


def _snapshot(alg: Any) -> dict:
    return {
        "actor": copy.deepcopy(alg.actor.state_dict()),
        "critic": copy.deepcopy(alg.critic.state_dict()),
        "optimizer": copy.deepcopy(alg.optimizer.state_dict()),
        "learning_rate": alg.learning_rate,
        "step": alg.storage.step,
    }


def _restore(alg: Any, snap: dict) -> None:
    alg.actor.load_state_dict(snap["actor"])
    alg.critic.load_state_dict(snap["critic"])
    alg.optimizer.load_state_dict(snap["optimizer"])
    alg.learning_rate = snap["learning_rate"]
    alg.storage.step = snap["step"]


def _outputs(alg: Any, mixed: bool) -> tuple[torch.Tensor, torch.Tensor]:
    """Log-probability of the stored actions and the value, on every stored transition."""
    st = alg.storage
    obs, actions = st.observations.flatten(0, 1), st.actions.flatten(0, 1)
    with torch.no_grad(), torch.autocast("cpu", dtype=torch.bfloat16, enabled=mixed):
        alg.actor(obs, stochastic_output=True)
        log_prob = alg.actor.get_output_log_prob(actions).float()
        value = alg.critic(obs).float()
    return log_prob, value


def compare(overrides: list[str], repeats: int) -> dict:
    cfg = compose_config([*overrides, "progress=false"])
    env = make_env(cfg)
    seconds = {"float32": [], "bfloat16": []}
    with tempfile.TemporaryDirectory() as log_dir, contextlib.redirect_stdout(io.StringIO()):
        runner = rsl_rl_runner(cfg, env, log_dir)
        alg = runner.alg
        update = alg.update
        found: dict = {}

        def measured_update() -> dict:
            snap = _snapshot(alg)
            for _ in range(repeats):
                for name, mixed in (("float32", False), ("bfloat16", True)):
                    _restore(alg, snap)
                    alg.use_mixed_precision = mixed
                    start = time.perf_counter()
                    update()
                    seconds[name].append(time.perf_counter() - start)
            _restore(alg, snap)
            alg.use_mixed_precision = False
            (lp32, v32), (lp16, v16) = _outputs(alg, False), _outputs(alg, True)
            found["log_prob"] = (lp16 - lp32).abs()
            found["value"] = (v16 - v32).abs()
            return update()

        alg.update = measured_update
        runner.learn(num_learning_iterations=1)
    fp32, bf16 = min(seconds["float32"]), min(seconds["bfloat16"])
    return {
        "task": cfg.task.name,
        "num_envs": env.num_envs,
        "samples_per_update": cfg.algo.num_steps_per_env * env.num_envs,
        "update_s": {"float32": fp32, "bfloat16": bf16},
        "speedup": fp32 / bf16,
        "log_prob_abs_diff": {"mean": float(found["log_prob"].mean()), "max": float(found["log_prob"].max())},
        "value_abs_diff": {"mean": float(found["value"].mean()), "max": float(found["value"].max())},
        "threads": torch.get_num_threads(),
    }


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description="PPO's update in float32 against bfloat16 autocast")
    parser.add_argument("overrides", nargs="*", help="config overrides, e.g. task=velocity_flat_g1_legs")
    parser.add_argument(
        "--repeats", type=int, default=3, help="updates timed in each precision (the fastest counts)"
    )
    parser.add_argument("--json", action="store_true", help="print the result as one JSON line")
    args = parser.parse_args(argv)
    r = compare(args.overrides, args.repeats)
    if args.json:
        print(json.dumps(r))
        return
    lp, v = r["log_prob_abs_diff"], r["value_abs_diff"]
    print(
        f"{r['task']}, {r['num_envs']} envs ({r['samples_per_update']} samples),"
        f" {r['threads']} torch threads:"
        f" update {r['update_s']['float32']:.2f} s float32, {r['update_s']['bfloat16']:.2f} s bfloat16"
        f" ({r['speedup']:.2f}x); log-prob off by {lp['mean']:.4f} (max {lp['max']:.3f}),"
        f" value by {v['mean']:.4f} (max {v['max']:.3f})"
    )


if __name__ == "__main__":
    main()
