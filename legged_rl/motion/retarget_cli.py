"""`legged-rl retarget SRC --robot g1 --out CLIP.npz [--report R.json]`.

SRC is a human motion (DeepMimic `.txt`, BVH), as a path or a path under the motion data folder
(`data.motion_data_dir`). Writes the clip atomically (`MotionClip.save`) and its report as JSON
(default: `<out stem>.report.json` beside the clip), and prints the report. Bad input raises
`MotionError` (a `UserError`): the top-level command prints one line and exits 2.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path
from typing import Any

from legged_rl.atomic import atomic_write_text
from legged_rl.motion.clip import MotionError


def configure(p: argparse.ArgumentParser) -> None:
    """Arguments of `legged-rl retarget` on its (sub)parser."""
    p.add_argument(
        "src", help="human motion: DeepMimic .txt or .bvh (a path, or one under the motion data folder)"
    )
    p.add_argument("--robot", default="g1", help="registered robot (default g1)")
    p.add_argument("--out", required=True, help="output clip .npz")
    p.add_argument("--report", help="report JSON (default: <out stem>.report.json beside the clip)")
    p.add_argument("--frames", help="source frame range START:STOP (Python slice, e.g. 0:90)")
    p.add_argument("--cycles", type=int, default=1, help="repeat a looping clip (DeepMimic 'wrap') N times")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a RetargetConfig field, e.g. --set iterations=12 --set smooth_sigma_s=0 (repeatable)",
    )
    p.set_defaults(func=cmd_retarget)


def parse_frames(text: str | None) -> tuple[int, int | None] | None:
    if text is None:
        return None
    start, sep, stop = text.partition(":")
    try:
        if not sep:
            raise ValueError
        return int(start or 0), (int(stop) if stop else None)
    except ValueError:
        raise MotionError(f"--frames {text!r}: expected START:STOP, e.g. 0:90") from None


def parse_config(items: list[str]) -> Any:
    """A `RetargetConfig` with the scalar fields named in `KEY=VALUE` items replaced."""
    from legged_rl.motion.retarget import RetargetConfig

    fields = {f.name: f for f in dataclasses.fields(RetargetConfig)}
    defaults = RetargetConfig()
    changes: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or key not in fields:
            raise MotionError(f"--set {item!r}: expected KEY=VALUE with KEY one of {', '.join(fields)}")
        current = getattr(defaults, key)
        try:
            if isinstance(current, bool):
                if value.lower() not in ("true", "false", "1", "0"):
                    raise ValueError
                changes[key] = value.lower() in ("true", "1")
            elif isinstance(current, dict):
                changes[key] = {**current, **json.loads(value)}
            elif isinstance(current, str):
                changes[key] = value
            elif current is None or isinstance(current, float):
                changes[key] = None if value.lower() == "none" else float(value)
            else:
                changes[key] = type(current)(value)
        except (ValueError, TypeError):
            raise MotionError(f"--set {item!r}: bad value for {key}") from None
    return dataclasses.replace(defaults, **changes)


def write_json(path: Path, obj: Any) -> None:
    """Write JSON atomically (a temp file beside it, then a rename)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, json.dumps(obj, indent=2, sort_keys=True) + "\n")


def format_report(report: dict[str, Any]) -> str:
    checks = report.get("checks", {})
    lines = [
        f"source: {report['source']}, {report['frames']} frames at {report['fps']:g} fps",
        f"IK: {report['ik_frames_per_s']:.1f} frames/s, {report['ik_iterations_mean']:.1f} iterations/frame",
        f"joint-limit violation: {report['max_joint_limit_violation_rad']:.2e} rad",
        f"floor penetration: {report['floor_penetration_m'] * 1000:.1f} mm",
        f"foot skating: {report['foot_skating_m_per_s']:.3f} m/s mean while a foot geom is within "
        f"{report['contact_height_m'] * 100:g} cm of the floor" + _checks_skate(report),
        f"key-body error: {report['key_body_error_mean_m'] * 100:.1f} cm mean, "
        f"{report['key_body_error_max_m'] * 100:.1f} cm max",
        f"root travel: {report['root_travel_m']:.2f} m",
    ]
    if checks:
        verdict = "PASS" if checks.get("passed") else "FAIL: " + "; ".join(checks.get("failures", []))
        lines.append(f"checks: {verdict}")
    return "\n".join(lines)


def _checks_skate(report: dict[str, Any]) -> str:
    skate = report.get("checks", {}).get("foot_skate", {})
    if skate.get("mean_mps") is None:
        return ""
    return (
        f"; {skate['mean_mps']:.3f} m/s by the checks (stance within {skate['stance_height_m'] * 100:g} cm)"
    )


def cmd_retarget(args: argparse.Namespace) -> None:
    from legged_rl.motion.data import resolve_motion_path
    from legged_rl.motion.human import load_human
    from legged_rl.motion.retarget import retarget

    out = Path(args.out)
    if out.suffix != ".npz":
        raise MotionError(f"--out {out}: a clip is saved as .npz")
    if args.cycles < 1:
        raise MotionError(f"--cycles {args.cycles}: must be >= 1")
    cfg = parse_config(args.set)
    frames = parse_frames(args.frames)
    human = load_human(resolve_motion_path(args.src), cycles=args.cycles)
    try:
        clip = retarget(human, args.robot, cfg, frames)
    except ImportError as err:
        raise MotionError(f"retargeting needs mink: {err}") from None
    except Exception as err:  # mink's own errors (no QP solution, a missing solver)
        if type(err).__module__.startswith("mink"):
            raise MotionError(f"{human.source}: IK failed ({type(err).__name__}: {err})") from None
        raise
    clip.save(out)
    report = clip.header["retarget_report"]
    report_path = Path(args.report) if args.report else out.with_name(f"{out.stem}.report.json")
    write_json(report_path, report)
    print(format_report(report))
    print(f"clip: {out}")
    print(f"report: {report_path}")
