"""Zero-shot FB against per-prompt PPO: for each reward prompt of an FB run's task, PPO trained on
that reward alone for as many env steps as the FB run collected, both scored alike.

Each prompt's FB z comes from `legged-rl prompt` (reward prompt over the run's buffer); the PPO
baseline trains `algo=ppo task.reward_prompt=<prompt>` on the same task, seed and env count. Both
are scored by `legged_rl.algos.fb.prompting.episode_scores` (the same seeded starts, the prompt's
mean per-step reward over full episodes, 0 after a fall) in two modes: each policy's mean action,
and actions drawn with each one's own training noise (PPO's learned std, FB's fixed truncated
normal), seeded. A short PPO run can depend on its noise (a gait its mean action does not keep up),
so the ratio FB / PPO is given per mode, and the headline takes each one's better mode.

    python scripts/fb_vs_ppo.py runs/fb_quad --ppo-root runs/fb_quad_ppo --json fb_vs_ppo.json
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import torch
from tensordict import TensorDict

from legged_rl.algos.fb.prompting import episode_scores, load_run, make_prompt, mean_step_reward
from legged_rl.logging.mcap_log import read_run_scalars, run_segments
from legged_rl.train import Runner, latest_checkpoint, load_run_config, make_env, ppo_config


def fb_env_steps(run_dir: Path) -> int:
    steps = read_run_scalars(run_segments(run_dir)).get("Train/env_steps", [])
    if not steps:
        raise SystemExit(f"{run_dir}: no Train/env_steps in its log")
    return int(steps[-1][1])


def train_ppo(fb_run: Path, prompt: str, run_dir: Path, env_steps: int, num_envs: int, threads: int) -> None:
    """PPO on the prompt's reward alone; skipped when run_dir already holds a checkpoint."""
    if any(run_dir.glob("model_*.pt")):
        return
    cfg = load_run_config(fb_run)
    iterations = math.ceil(env_steps / (num_envs * 24))  # PPO's default 24 steps per env
    overrides = [
        f"task={cfg.task.name}",
        "algo=ppo",
        f"task.reward_prompt={prompt}",
        f"num_envs={num_envs}",
        f"max_iterations={iterations}",
        f"seed={cfg.seed}",
        f"backend.num_threads={threads}",
        f"run_dir={run_dir}",
        "progress=false",
    ]
    env = {**os.environ, "OMP_NUM_THREADS": str(threads)}
    subprocess.run([sys.executable, "-m", "legged_rl.cli", "train", *overrides], check=True, env=env)


def ppo_actor(run_dir: Path, sampled: bool, seed: int):
    """The PPO run's actor as `act(policy_obs) -> actions`: its mean, or a seeded draw of its
    Gaussian (rsl-rl's own distribution, learned std)."""
    cfg = load_run_config(run_dir)
    with contextlib.redirect_stdout(io.StringIO()):
        runner = Runner(
            make_env(cfg, num_envs=1), ppo_config(cfg), log_dir=tempfile.mkdtemp(), progress=False
        )
    runner.load(str(latest_checkpoint(run_dir)))
    actor = runner.alg.actor
    torch.manual_seed(seed)  # rsl-rl's distribution draws from torch's global stream

    @torch.no_grad()
    def act(policy: torch.Tensor, _t: int) -> torch.Tensor:
        obs = TensorDict({"policy": policy}, batch_size=[policy.shape[0]])
        return actor(obs, stochastic_output=sampled)

    return act


def fb_actor(fb_run, z: torch.Tensor, sampled: bool, seed: int):
    generator = torch.Generator().manual_seed(seed)
    bound = fb_run.cfg.algo.action_bound

    @torch.no_grad()
    def act(policy: torch.Tensor, _t: int) -> torch.Tensor:
        return fb_run.agent.act(policy, z, explore=sampled, generator=generator) * bound

    return act


def score(cfg, act, prompt: str, episodes: int, seed: int) -> float:
    values = episode_scores(cfg, act, episodes, seed, lambda env, _goal, _t: env.prompt_reward(prompt))
    return mean_step_reward(values)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("fb_run", type=Path)
    parser.add_argument("--ppo-root", type=Path, required=True, help="one PPO run per prompt in here")
    parser.add_argument("--prompts", nargs="+", help="default: every prompt of the task")
    parser.add_argument("--num-envs", type=int, help="PPO's env count (default: the FB run's)")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--episodes", type=int, default=16)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", type=Path, required=True)
    args = parser.parse_args()

    fb_cfg = load_run_config(args.fb_run)
    steps = fb_env_steps(args.fb_run)
    num_envs = args.num_envs or fb_cfg.num_envs
    prompts = args.prompts or sorted(fb_cfg.task.prompts)
    report = {
        "fb_run": str(args.fb_run),
        "fb_checkpoint": latest_checkpoint(args.fb_run).name,
        "env_steps": steps,
        "episodes": args.episodes,
        "seed": args.seed,
        "rows": [],
    }
    fb_run = load_run(args.fb_run)
    for prompt in prompts:
        spec = f"reward={prompt}"
        record = json.loads(
            make_prompt(args.fb_run, spec, episodes=args.episodes, seed=args.seed).read_text()
        )
        z = torch.tensor(record["z"])
        ppo_dir = args.ppo_root / prompt
        train_ppo(args.fb_run, prompt, ppo_dir, steps, num_envs, args.threads)
        ppo_cfg = load_run_config(ppo_dir)
        row = {"prompt": prompt, "ppo_run": str(ppo_dir), "random_z": record["eval"]["random_z_mean"]}
        for mode, sampled in (("mean", False), ("sampled", True)):
            fb = score(fb_run.cfg, fb_actor(fb_run, z, sampled, args.seed), prompt, args.episodes, args.seed)
            ppo_act = ppo_actor(ppo_dir, sampled, args.seed)
            ppo = score(ppo_cfg, ppo_act, prompt, args.episodes, args.seed)
            row |= {f"fb_{mode}": fb, f"ppo_{mode}": ppo}
        fb_best, ppo_best = max(row["fb_mean"], row["fb_sampled"]), max(row["ppo_mean"], row["ppo_sampled"])
        row |= {
            "fb_best": fb_best,
            "ppo_best": ppo_best,
            "ratio": fb_best / ppo_best if ppo_best > 0 else None,
        }
        report["rows"].append(row)
        args.json.write_text(json.dumps(report, indent=2) + "\n")
        print(json.dumps(row), flush=True)
    ratios = [r["ratio"] for r in report["rows"] if r["ratio"] is not None]
    report["mean_ratio"] = sum(ratios) / len(ratios) if ratios else None
    args.json.write_text(json.dumps(report, indent=2) + "\n")
    print(f"mean FB/PPO ratio over {len(ratios)} prompts: {report['mean_ratio']}")


if __name__ == "__main__":
    main()
