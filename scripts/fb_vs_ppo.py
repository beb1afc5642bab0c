"""Zero-shot FB against per-prompt PPO: for each reward prompt of an FB run's task, PPO trained on
that reward alone for as many env steps as the FB run collected, both scored alike.

Each prompt's FB z comes from `legged-rl prompt` (reward prompt over the run's buffer); the PPO
baseline trains `algo=ppo task.reward_prompt=<prompt>` on the same task, seed and env count. Both
are scored by `legged_rl.algos.fb.prompting.episode_scores`: noise-free actions, the same seeded
starts, the prompt's mean per-step reward over full episodes (0 after a fall). The ratio is FB / PPO.

    python scripts/fb_vs_ppo.py runs/fb_quad --ppo-root runs/fb_quad_ppo --json fb_vs_ppo.json
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import onnxruntime as ort
import torch

from legged_rl.algos.fb.prompting import episode_scores, make_prompt, mean_step_reward
from legged_rl.export.onnx_export import export_run
from legged_rl.logging.mcap_log import read_run_scalars, run_segments
from legged_rl.train import latest_checkpoint, load_run_config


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


def onnx_actor(run_dir: Path):
    """The PPO run's exported actor as `act(policy_obs) -> actions` (its mean, noise-free)."""
    path = export_run(run_dir, run_dir / "policy.onnx")
    session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    name = session.get_inputs()[0].name

    def act(policy: torch.Tensor) -> torch.Tensor:
        rows = [session.run(None, {name: row[None].numpy().astype(np.float32)})[0][0] for row in policy]
        return torch.from_numpy(np.stack(rows))

    return act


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
    for prompt in prompts:
        record = json.loads(
            make_prompt(args.fb_run, f"reward={prompt}", episodes=args.episodes, seed=args.seed).read_text()
        )
        ppo_dir = args.ppo_root / prompt
        train_ppo(args.fb_run, prompt, ppo_dir, steps, num_envs, args.threads)
        ppo_cfg = load_run_config(ppo_dir)
        ppo_values = episode_scores(
            ppo_cfg,
            onnx_actor(ppo_dir),
            args.episodes,
            args.seed,
            lambda env, _, p=prompt: env.prompt_reward(p),
        )
        ppo = mean_step_reward(ppo_values)
        fb, random_mean = record["eval"]["prompt"], record["eval"]["random_z_mean"]
        row = {
            "prompt": prompt,
            "fb": fb,
            "random_z": random_mean,
            "ppo": ppo,
            "ppo_run": str(ppo_dir),
            "ratio": fb / ppo if ppo > 0 else None,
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
