"""A tracker on several clips: `legged-rl eval POLICY --motion A.csv --motion B.npz --motion FOLDER/`
gives one report row per clip and a summary over them (numpy only, as the evaluator).

Each clip is a plain evaluation (`sim2sim.evaluate` with that clip), written to its own subfolder
`<out>/<index>_<clip name>/`; `<out>/report.json` holds the rows and the summary:
`success_rate` (successful episodes over all episodes), `clips_tracked` (clips whose every episode
succeeded), and the means over clips of each clip's `tracked_share` (the mean share of the clip's
frames played before it was lost, 1 for a clip tracked whole) and mean `mpjpe_anchor_mm`, `mpjpe_global_mm`,
`joint_error_rad` and `root_drift_m` (the `motion` kind's measures, `eval/motion.py`); each row's
`lost` lists its failed episodes with when and why the clip was lost (`eval/motion_loss.py`). Every clip
is loaded and checked before the first is run, so a bad one is refused before any work.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from legged_rl.contract.rules import ContractError
from legged_rl.errors import UserError
from legged_rl.eval.motion import params_with_clip
from legged_rl.eval.policy import load_policy
from legged_rl.eval.sim2sim import (
    TRACKER_KINDS,
    EvalSettings,
    evaluate,
    make_out_dir,
    report_name,
    write_report,
)

CLIP_SUFFIXES = (".csv", ".npz")
ROW_KEYS = ("successes", "episodes", "frames_tracked", "clip_frames", "mpjpe_anchor_mm", "mpjpe_global_mm")
ROW_KEYS += ("joint_error_rad", "root_drift_m")
LOSS_KEYS = ("episode", "lost_at_s", "lost_test", "lost_cause", "lost_detail")
MEAN_KEYS = ("tracked_share", "mpjpe_anchor_mm", "mpjpe_global_mm", "joint_error_rad", "root_drift_m")


def clip_files(motions: list[str]) -> list[Path]:
    """Each `--motion` as files: a file as it is (a path under the motion data folder too), a folder
    as the .csv and .npz clips in it and below, sorted. A folder without clips is refused."""
    from legged_rl.motion.data import resolve_motion_path

    files: list[Path] = []
    for motion in motions:
        path = resolve_motion_path(motion)
        if path.is_dir():
            found = sorted(p for p in path.rglob("*") if p.suffix.lower() in CLIP_SUFFIXES and p.is_file())
            if not found:
                raise UserError(f"--motion {motion}: the folder holds no .csv or .npz clip")
            files += found
        else:
            files.append(path)
    return files


def check_clips(policy_path: Path, clips: list[Path]) -> None:
    """Load every clip against the policy (its joints, bodies and rate): a bad one is one line."""
    contract = load_policy(Path(policy_path))[1]
    if contract.command_kind not in TRACKER_KINDS:
        raise ContractError(
            f"--motion needs a tracker; this policy's command kind is '{contract.command_kind}'"
        )
    for clip in clips:
        params_with_clip(contract.command_params, clip, contract.joint_names)


def evaluate_clips(
    policy_path: Path,
    clips: list[Path],
    out_dir: Path,
    model_path: str | Path | None = None,
    settings: EvalSettings | None = None,
) -> dict:
    """Evaluate the tracker on each clip; write and return the summary report."""
    settings = settings or EvalSettings()
    out_dir = Path(out_dir)
    check_clips(policy_path, clips)
    make_out_dir(out_dir)
    rows = []
    for index, clip in enumerate(clips):
        folder = out_dir / f"{index:02d}_{clip.stem}"
        report = evaluate(policy_path, folder, model_path, dataclasses.replace(settings, motion=str(clip)))
        rows.append(
            {
                "clip": report_name(clip, out_dir),
                "success": bool(report["success"]),
                **{k: report[k] for k in ROW_KEYS},
                "tracked_share": report["frames_tracked"] / report["clip_frames"],
                "lost": [
                    {k: e[k] for k in LOSS_KEYS} for e in report["per_episode"] if e["lost_test"] is not None
                ],
                "report": report_name(folder / "report.json", out_dir),
            }
        )
    episodes = sum(r["episodes"] for r in rows)
    summary = {
        "policy": report_name(policy_path, out_dir),
        "seed": settings.seed,
        "clips": len(rows),
        "clips_tracked": sum(r["success"] for r in rows),
        "success_rate": sum(r["successes"] for r in rows) / episodes,
        **{k: float(np.mean([r[k] for r in rows])) for k in MEAN_KEYS},
        "per_clip": rows,
    }
    write_report(summary, out_dir)
    return summary


def format_rows(summary: dict) -> str:
    """The report as a plain-text table: one row per clip, then the summary line."""
    lines = [
        f"{'clip':<48} {'success':>8} {'frames':>7} {'MPJPE anchor':>13} {'global':>8}"
        f" {'joint':>7} {'drift':>7}"
    ]
    for r in summary["per_clip"]:
        lines.append(
            f"{r['clip'][-48:]:<48} {r['successes']:>4}/{r['episodes']:<3} {r['frames_tracked']:>7.0f}"
            f" {r['mpjpe_anchor_mm']:>10.1f} mm {r['mpjpe_global_mm']:>8.1f} {r['joint_error_rad']:>7.3f}"
            f" {r['root_drift_m']:>7.3f}"
        )
    lines.append(
        f"{summary['clips']} clips: success rate {summary['success_rate']:.2f},"
        f" {summary['clips_tracked']} tracked whole, {summary['tracked_share']:.2f} of each clip"
        f" played before its loss; MPJPE {summary['mpjpe_anchor_mm']:.1f} mm (anchor"
        f" frame), {summary['mpjpe_global_mm']:.1f} mm (global), joint error"
        f" {summary['joint_error_rad']:.3f} rad, root drift {summary['root_drift_m']:.3f} m"
    )
    return "\n".join(lines)
