"""`legged-rl motion info|validate|render CLIP`.

CLIP is a path, or a path under the motion data folder (`data.motion_data_dir`). Formats, by file:
our clip NPZ (has a `header` entry), a G1 Moves training NPZ (`body_pos_w`, ...), a G1 Moves CSV,
and for `info` also human mocap (DeepMimic `.txt`, BVH) through `legged_rl.motion.human`.
Bad input raises `MotionError`, which the top-level command prints as one line with exit code 2;
`validate` exits 1 when the clip fails a check.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from legged_rl.errors import one_line
from legged_rl.motion.clip import MotionClip, MotionError

HUMAN_SUFFIXES = (".txt", ".bvh")
ROBOT_SUFFIXES = (".npz", ".csv")
EXIT_FAILED_CHECK = 1


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add `motion` and its subcommands to the top-level parser's subparsers."""
    p = sub.add_parser("motion", help="inspect, check and render motion clips (info, validate, render)")
    msub = p.add_subparsers(dest="motion_command", required=True)

    q = msub.add_parser("info", help="duration, fps, frames, joints or skeleton, root travel")
    q.add_argument("clip", help="clip file (.npz, G1 .csv, DeepMimic .txt, .bvh)")
    q.add_argument("--robot", help="robot of a G1 file or our NPZ (default: the clip's own)")
    q.set_defaults(func=cmd_info)

    q = msub.add_parser("validate", help="joint limits, floor penetration, foot skating; exit 1 on failure")
    q.add_argument("clip", help="robot clip (.npz or G1 .csv)")
    q.add_argument("--robot", help="registered robot to check against (default: the clip's own)")
    q.add_argument("--max-joint-violation", type=float, help="rad beyond a joint's range")
    q.add_argument("--max-penetration", type=float, help="m below the floor")
    q.add_argument("--max-skate", type=float, help="mean horizontal speed of a stance foot, m/s")
    q.add_argument("--stance-height", type=float, help="a foot lower than this is in stance, m")
    q.add_argument("--json", help="also write the report here")
    q.set_defaults(func=cmd_validate)

    q = msub.add_parser("render", help="MP4 of the clip on the robot (offscreen MuJoCo)")
    q.add_argument("clip", help="robot clip (.npz or G1 .csv)")
    q.add_argument("--out", required=True, help="output .mp4")
    q.add_argument("--robot", help="registered robot to render on (default: the clip's own)")
    q.add_argument("--fps", type=float, default=30.0)
    q.add_argument("--width", type=int, default=640)
    q.add_argument("--height", type=int, default=480)
    q.set_defaults(func=cmd_render)
    return p


# --- loading ---------------------------------------------------------------------------------------


def load_robot_clip(path: str | Path, robot: str | None = None) -> tuple[MotionClip, str, str]:
    """A robot clip from any supported file, its format's description, and the robot model path the
    clip is checked against (its joints are verified to exist there)."""
    from legged_rl.motion import fk
    from legged_rl.motion.data import G1, load_model, resolve_motion_path, robot_spec

    p = resolve_motion_path(path)
    suffix = p.suffix.lower()
    if suffix in HUMAN_SUFFIXES:
        raise MotionError(f"{p}: a human motion; retarget it to a robot first (`motion info` reads it)")
    if suffix not in ROBOT_SUFFIXES:
        raise MotionError(f"{p}: unknown motion file type '{p.suffix}' (known: .npz, .csv, .txt, .bvh)")
    if robot is not None:
        robot_spec(robot)  # unknown names fail here
    if suffix == ".csv" or _is_g1_moves_npz(p):
        if robot not in (None, G1.name):
            raise MotionError(f"{p}: a G1 Moves file holds G1 clips, not '{robot}'")
        from legged_rl.motion.g1_csv import load_g1_csv, load_g1_npz

        if suffix == ".csv":
            return load_g1_csv(p), "G1 Moves CSV (60 fps, root quaternion x y z w)", G1.model
        return load_g1_npz(p), "G1 Moves training NPZ (the dataset's own FK)", G1.model
    clip = MotionClip.load(p)
    model_path = robot_spec(robot).model if robot else str(clip.header["robot_model"])
    try:
        fk.joint_ids(load_model(model_path), clip.joint_names)
    except MotionError as err:
        raise MotionError(f"{p}: {err} ({model_path})") from None
    return clip, f"legged_rl clip NPZ (format {clip.header['format_version']})", model_path


def _is_g1_moves_npz(path: Path) -> bool:
    if path.suffix.lower() != ".npz":
        return False
    try:
        with np.load(path, allow_pickle=False) as npz:
            return "header" not in npz.files and "body_pos_w" in npz.files
    except Exception as err:
        raise MotionError(f"{path}: not a readable NPZ ({one_line(err)})") from None


def root_travel(xy: np.ndarray) -> tuple[float, float]:
    """Straight-line xy distance start to end and xy path length, m, of a (T, 2+) track."""
    xy = np.asarray(xy)[:, :2]
    return float(np.linalg.norm(xy[-1] - xy[0])), float(np.linalg.norm(np.diff(xy, axis=0), axis=1).sum())


# --- commands --------------------------------------------------------------------------------------


def cmd_info(args: argparse.Namespace) -> None:
    from legged_rl.motion.data import resolve_motion_path

    path = resolve_motion_path(args.clip)
    if path.suffix.lower() in HUMAN_SUFFIXES:
        _human_info(path)
        return
    clip, fmt, model_path = load_robot_clip(path, args.robot)
    straight, length = root_travel(clip.root_pos)
    print(f"clip: {path}")
    print(f"format: {fmt}")
    print(f"frames: {clip.num_frames}, fps: {clip.fps:g}, duration: {clip.duration_s:.2f} s")
    print(f"root travel: {straight:.2f} m start to end (xy), path {length:.2f} m")
    z = clip.root_pos[:, 2]
    print(f"root height: {z.min():.3f} to {z.max():.3f} m")
    print(f"robot model: {model_path}")
    print(f"joints ({clip.num_joints}): {', '.join(clip.joint_names)}")
    print(f"bodies ({len(clip.body_names)}): {', '.join(clip.body_names)}")
    for key in ("source", "licence", "attribution", "made_by"):
        print(f"{key}: {clip.header.get(key, '')}")


def _human_info(path: Path) -> None:
    try:
        from legged_rl.motion.human import load_human
    except ImportError:
        raise MotionError(
            f"{path}: human motion readers are not installed (legged_rl.motion.human)"
        ) from None
    try:
        motion = load_human(path)
    except MotionError:
        raise
    except (ValueError, KeyError, IndexError, OSError) as err:
        raise MotionError(f"{path}: {str(err).splitlines()[0] if str(err) else type(err).__name__}") from None
    positions = np.asarray(motion.positions)
    frames = positions.shape[0]
    root = next((j for j, parent in enumerate(motion.parents) if parent < 0), 0)
    straight, length = root_travel(positions[:, root])
    print(f"clip: {path}")
    print(f"format: human motion ({getattr(motion, 'source', '') or path.suffix})")
    print(f"frames: {frames}, fps: {motion.fps:g}, duration: {motion.duration_s:.2f} s")
    print(f"root travel: {straight:.2f} m start to end (xy), path {length:.2f} m")
    z = positions[:, root, 2]
    print(f"root height: {z.min():.3f} to {z.max():.3f} m")
    print(f"skeleton ({len(motion.names)} joints):")
    for name, parent in zip(motion.names, motion.parents, strict=True):
        print(f"  {name} <- {motion.names[parent] if parent >= 0 else '(root)'}")
    print(f"licence: {getattr(motion, 'licence', '')}")


def cmd_validate(args: argparse.Namespace) -> int:
    from legged_rl.motion.checks import CheckThresholds, validate_clip
    from legged_rl.motion.data import load_model, robot_for_model

    clip, fmt, model_path = load_robot_clip(args.clip, args.robot)
    chosen = {
        "max_joint_limit_violation_rad": args.max_joint_violation,
        "max_floor_penetration_m": args.max_penetration,
        "max_mean_foot_skate_mps": args.max_skate,
        "stance_height_m": args.stance_height,
    }
    thresholds = CheckThresholds(**{k: v for k, v in chosen.items() if v is not None})
    spec = robot_for_model(model_path)
    report = validate_clip(clip, load_model(model_path), spec.foot_bodies if spec else None, thresholds)
    report["clip"], report["robot_model"] = str(args.clip), model_path
    for line in format_report(report, clip):
        print(line)
    if args.json:
        from legged_rl.atomic import atomic_write_json

        if Path(args.json).is_dir():
            raise MotionError(f"--json {args.json} is a folder; give the report file's path")
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        atomic_write_json(Path(args.json), report)
        print(f"report: {args.json}")
    return 0 if report["passed"] else EXIT_FAILED_CHECK


def format_report(report: dict[str, Any], clip: MotionClip) -> list[str]:
    """The validate report as printed lines."""
    th, j, f, s = report["thresholds"], report["joint_limits"], report["floor"], report["foot_skate"]
    lines = [
        f"clip: {report['clip']} ({clip.num_frames} frames, {clip.fps:g} fps, {clip.duration_s:.2f} s)",
        f"joint limits: {j['max_violation_rad']:.4f} rad beyond range at most ({j['worst_joint']}, frame "
        f"{j['worst_frame']}; {j['frames_violating']} frames) [limit {th['max_joint_limit_violation_rad']}]",
        f"floor: lowest collision point {f['min_height_m']:+.4f} m ({f['lowest_body']}, frame "
        f"{f['lowest_frame']}), penetration {f['max_penetration_m']:.4f} m "
        f"[limit {th['max_floor_penetration_m']}]",
    ]
    for name, foot in s["feet"].items():
        if foot["mean_mps"] is None:
            lines.append(f"foot skate: {name} never in stance (below {s['stance_height_m']} m)")
            continue
        lines.append(
            f"foot skate: {name} mean {foot['mean_mps']:.3f} m/s, max {foot['max_mps']:.2f} m/s, stance "
            f"{100 * foot['stance_fraction']:.0f}% of frames [limit mean {th['max_mean_foot_skate_mps']}]"
        )
    if not s["feet"]:
        lines.append("foot skate: no feet known for this robot (skipped)")
    lines.append("PASS" if report["passed"] else "FAIL: " + "; ".join(report["failures"]))
    return lines


def cmd_render(args: argparse.Namespace) -> None:
    from legged_rl.motion.data import load_model, robot_for_model
    from legged_rl.motion.render import RenderSettings, render_clip

    clip, _, model_path = load_robot_clip(args.clip, args.robot)
    spec = robot_for_model(model_path)
    scene = load_model(spec.scene if spec else model_path)
    settings = RenderSettings(fps=args.fps, width=args.width, height=args.height)
    out = render_clip(clip, scene, Path(args.out), settings)
    print(f"video: {out}")
