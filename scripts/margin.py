"""Margin, not luck: a policy's success protocol at several evaluation seeds, and its robustness
settings, against the success limits and the tighter margin limits of issue 22.

    python scripts/margin.py POLICY.onnx --out DIR [--seeds 0 1 2 3 4] [--robustness]
        [--lin-margin 0.17] [--yaw-margin 0.25] [--json DIR/margin.json]

Each seed's episodes draw their own commands (same protocol: the contract's `success` block), on
the robot's target model. Exit code 0 only if every seed passes within the margins and, with
--robustness, every setting passes the protocol.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from legged_rl.eval.robustness import robustness
from legged_rl.eval.sim2sim import load_policy
from legged_rl.eval.success import sim2sim_success
from legged_rl.sim.model import resolve_asset


def _row(name: str, verdict: dict) -> dict:
    keys = ("success", "falls", "episodes", "lin_vel_rmse_mps", "yaw_rate_rmse_radps")
    return {"name": name, **{k: verdict[k] for k in keys}}


def _line(row: dict, within: bool | None = None) -> str:
    verdict = "PASS" if row["success"] else "FAIL"
    margin = "" if within is None else ("  within margin" if within else "  OUTSIDE margin")
    return (
        f"{row['name']:18s} {verdict}  falls {row['falls']}/{row['episodes']}"
        f"  lin {row['lin_vel_rmse_mps']:.3f}  yaw {row['yaw_rate_rmse_radps']:.3f}{margin}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("policy", type=Path)
    parser.add_argument("--out", type=Path, required=True, help="folder for the evaluations")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    parser.add_argument("--robustness", action="store_true", help="also every --robustness setting (seed 0)")
    parser.add_argument("--lin-margin", type=float, default=0.17, help="m/s, at every seed")
    parser.add_argument("--yaw-margin", type=float, default=0.25, help="rad/s, at every seed")
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()

    contract = load_policy(args.policy)[1]
    target_name = contract.target_model or contract.default_model  # as the contract names it
    target = resolve_asset(target_name)
    seeds = []
    for seed in args.seeds:
        report = sim2sim_success(args.policy, args.out / f"seed_{seed}", target, seed=seed)
        row = _row(f"seed {seed}", report["verdict"])
        row["within_margin"] = bool(
            row["success"]
            and row["lin_vel_rmse_mps"] <= args.lin_margin
            and row["yaw_rate_rmse_radps"] <= args.yaw_margin
        )
        seeds.append(row)
        print(_line(row, row["within_margin"]), flush=True)
    settings = []
    if args.robustness:
        summary = robustness(args.policy, args.out / "robustness", target)
        settings = [_row(r["name"], r) for r in summary["settings"]]
        for row in settings:
            print(_line(row), flush=True)
    ok = all(r["within_margin"] for r in seeds) and all(r["success"] for r in settings)
    result = {
        "policy": str(args.policy),
        "target": str(target_name),
        "margins": {"lin_vel_rmse_mps": args.lin_margin, "yaw_rate_rmse_radps": args.yaw_margin},
        "seeds": seeds,
        "robustness": settings,
        "pass": ok,
    }
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=2) + "\n")
    print("MARGIN PASS" if ok else "MARGIN FAIL")
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
