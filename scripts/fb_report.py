"""Prompt, export and sim2sim-evaluate an FB run; write one JSON of what docs/fb.md reports.

    python scripts/fb_report.py runs/fbcpr_g1 --json docs/fbcpr_g1_eval.json \\
        --prompt goal=g1/g1_moves/bonus/B_HandsUp.csv@3.0 \\
        --prompt motion=assets/motions/g1/deepmimic_walk.npz --model pkg://.../unitree_g1/scene.xml

Every step is a `legged-rl` command, so the report is what a user gets:
- `legged-rl prompt` (its function) for every reward prompt of the task and each `--prompt` spec,
  each scored in the training env against 8 random z's;
- `legged-rl export` of the actor and B, every prompt in the contract (to `--export`);
- `legged-rl eval --prompt` of each prompt on each `--model` (default: the training model).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

from legged_rl.algos.fb.prompting import make_prompt
from legged_rl.logging.mcap_log import read_run_scalars, run_segments
from legged_rl.train import load_run_config

REPORT_KEYS = ("metric", "episodes", "prompt", "random_z_mean")
"""What each prompt's record says of its score in the training env."""


def legged_rl(*args: str) -> None:
    print("$ legged-rl", " ".join(args), flush=True)
    subprocess.run([sys.executable, "-m", "legged_rl.cli", *args], check=True)


def run_block(run: Path) -> dict:
    """The run's budget, from its log."""
    scalars = read_run_scalars(run_segments(run))

    def total(key: str) -> float:
        return sum(v for _, v in scalars[key])

    lengths = scalars.get("Episode/length_s")
    return {
        "env_steps": int(scalars["Train/env_steps"][-1][1]),
        "updates": int(scalars["Train/total_updates"][-1][1]),
        "minutes_collecting_and_updating": round(
            (total("Perf/collection_time") + total("Perf/learning_time")) / 60, 1
        ),
        "minutes_updating": round(total("Perf/learning_time") / 60, 1),
        "last_mean_episode_length_s": lengths[-1][1] if lengths else None,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path)
    parser.add_argument("--json", type=Path, required=True)
    parser.add_argument(
        "--prompt", action="append", default=[], help="a goal= or motion= spec besides the rewards"
    )
    parser.add_argument("--model", action="append", default=[], help="MJCF to evaluate on (repeatable)")
    parser.add_argument("--export", type=Path, help="the exported policy (default RUN/export/policy.onnx)")
    parser.add_argument("--machine", default="2-core VM", help="where the run trained, for the report")
    parser.add_argument("--episodes", type=int, default=8, help="training-env episodes per prompt")
    parser.add_argument("--sim2sim-episodes", type=int, default=5)
    parser.add_argument("--duration", type=float, default=20.0, help="seconds per sim2sim episode")
    args = parser.parse_args()
    run = args.run
    cfg = load_run_config(run)

    specs = [f"reward={name}" for name in cfg.task.prompts] + args.prompt
    training_env = {}
    for spec in specs:
        print(f"$ legged-rl prompt {run} {spec} --episodes {args.episodes}", flush=True)
        record = json.loads(make_prompt(run, spec, episodes=args.episodes).read_text())
        training_env[record["name"]] = {"kind": record["kind"]} | {k: record["eval"][k] for k in REPORT_KEYS}
    names = list(training_env)

    policy = args.export or run / "export" / "policy.onnx"
    legged_rl("export", str(run), "--out", str(policy))
    rows = []
    for model in args.model or [None]:
        for name in names:
            out = run / "export" / "eval" / f"{name}_{len(rows)}"
            extra = ["--model", model] if model else []
            legged_rl(
                "eval", str(policy), "--prompt", name, "--no-video", "--out", str(out), *extra,
                "--episodes", str(args.sim2sim_episodes), "--duration", str(args.duration),
            )  # fmt: skip
            report = json.loads((out / "report.json").read_text())
            scalars = {k: v for k, v in report.items() if isinstance(v, (int, float)) or v is None}
            rows.append({"prompt": name, "kind": report["prompt_kind"], "model": report["model"]} | scalars)
            args.json.write_text(json.dumps({"rows": rows}, indent=1) + "\n")  # partial, in case of a stop

    result = {
        "machine": args.machine,
        "run": {"path": str(run), "task": cfg.task.name} | run_block(run),
        "training_env_prompts": training_env,
        "policy": str(policy),
        "rows": rows,
    }
    args.json.write_text(json.dumps(result, indent=1) + "\n")
    print(f"report -> {args.json}")


if __name__ == "__main__":
    main()
