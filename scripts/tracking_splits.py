"""A universal tracker on both splits of its library: the clips it trained on and the held-out ones.

    python scripts/tracking_splits.py RUN POLICY.onnx --out DIR [--episodes 1 [1]] [--seed 0]
        [--splits validation training]

RUN is the run folder whose config names the library (`task.motion.clips`, `validation_clips`);
POLICY any export of it (the teacher's, a student's). `--episodes` gives each split's episodes per
clip (one number: the same for every split; e.g. `--episodes 3 1`: 3 on the held-out clips, 1 on the
many training ones). Each split is evaluated as `legged-rl eval
POLICY --motion ...` does several clips, in `DIR/<split>/` (a row per clip and a summary,
report.json);
`DIR/splits.md` tabulates both summaries and every clip that failed an episode, with when each failed
episode lost it and why (`legged_rl/eval/motion_loss.py`: out of joint range, a ground contact,
a fall, or an end effector's drift).
"""

from __future__ import annotations

import argparse
import sys
from collections import Counter
from pathlib import Path

from legged_rl.errors import UserError
from legged_rl.eval.motion_clips import evaluate_clips, format_rows
from legged_rl.eval.sim2sim import EvalSettings
from legged_rl.motion.data import expand_clips
from legged_rl.train import load_run_config
from tasks.tracking.universal import training_clips


def split_clips(run: Path) -> dict[str, list[Path]]:
    motion = load_run_config(run).task.motion
    held = list(motion.validation_clips)
    return {
        "validation": expand_clips(held, setting="task.motion.validation_clips") if held else [],
        "training": training_clips(motion),
    }


SUMMARY_HEADER = (
    "| clips | success rate | clips tracked | share played | MPJPE anchor / global (mm) | joint error (rad) |"
)


def summary_cells(r: dict) -> str:
    """One split's summary as table cells (the columns of SUMMARY_HEADER)."""
    return (
        f"| {len(r['per_clip'])} | {r['success_rate']:.2f} | {r['clips_tracked']} | {r['tracked_share']:.2f} "
        f"| {r['mpjpe_anchor_mm']:.1f} / {r['mpjpe_global_mm']:.1f} | {r['joint_error_rad']:.3f} |"
    )


def markdown(reports: dict[str, dict]) -> str:
    lines = ["| split " + SUMMARY_HEADER, "|---" * 7 + "|"]
    lines += [f"| {split} {summary_cells(r)}" for split, r in reports.items()]
    failed = [
        (s, row) for s, r in reports.items() for row in r["per_clip"] if row["successes"] < row["episodes"]
    ]
    if failed:
        lines += ["", "| split | failed clip | successes | lost at (s) | why |", "|---|---|---|---|---|"]
        lines += [
            f"| {s} | {Path(row['clip']).name} | {row['successes']}/{row['episodes']} "
            f"| {', '.join(lost_times(row))} | {loss_reasons(row)} |"
            for s, row in failed
        ]
    return "\n".join(lines) + "\n"


def lost_times(row: dict) -> list[str]:
    return [f"{lost['lost_at_s']:.1f}" for lost in row["lost"]]


def loss_reason(lost: dict) -> str:
    """One failed episode's cause as a table cell: the cause, and the test that fired (a fall or a
    drift) or what was found in the reference (a joint past its range, a ground contact)."""
    if lost["lost_cause"] in ("fall", "drift"):
        return f"{lost['lost_cause']} ({lost['lost_test']})"
    return f"{lost['lost_cause']}: {lost['lost_detail']}"


def loss_reasons(row: dict) -> str:
    """A clip's failed episodes' causes, each once, with how many episodes it ended."""
    counts = Counter(loss_reason(lost) for lost in row["lost"])
    return "; ".join(f"{reason} x{n}" if n > 1 else reason for reason, n in counts.items())


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path)
    parser.add_argument("policy", type=Path)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--episodes", type=int, nargs="+", default=[1])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--splits", nargs="+", default=["validation", "training"])
    args = parser.parse_args(argv)
    if len(args.episodes) not in (1, len(args.splits)) or min(args.episodes) < 1:
        print(
            f"tracking_splits: error: --episodes takes one count >= 1 or one per split {args.splits}",
            file=sys.stderr,
        )
        return 2
    counts = args.episodes * len(args.splits) if len(args.episodes) == 1 else args.episodes
    episodes = dict(zip(args.splits, counts, strict=True))
    try:
        clips = split_clips(args.run)
        reports = {}
        for split in args.splits:
            if not clips.get(split):
                print(f"{split}: no clips in {args.run}'s config", file=sys.stderr)
                continue
            settings = EvalSettings(seed=args.seed, episodes=episodes[split], video=False)
            reports[split] = evaluate_clips(args.policy, clips[split], args.out / split, settings=settings)
            print(f"{split}:\n{format_rows(reports[split])}")
    except UserError as err:
        print(f"tracking_splits: error: {err}", file=sys.stderr)
        return 2
    if not reports:
        return 2
    text = markdown(reports)
    (args.out / "splits.md").write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
