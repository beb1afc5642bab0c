"""Gait against a reference clip: velocity policies walking at fixed forward commands in sim2sim,
measured the same way as the clip (issue 23: AMP against a task-only policy).

    python scripts/amp_gait.py amp=A.onnx task_only=B.onnx --clip assets/motions/g1/deepmimic_walk.npz
        [--speeds 0.5 1.0] [--seconds 12] [--settle 2] [--model MJCF] [--json OUT.json]
        [--markdown OUT.md] [--frame OUT.png]

Each policy walks `--seconds` at each speed (vy = yaw rate = 0) on its target model (default: the
contract's sim2sim target), from the default pose; the first `--settle` seconds are left out. From
the body positions of the feet (`--feet`, the G1's ankle roll links by default) and the joint
angles, for the policy's rollout and for the clip alike:

- stance: a foot is in stance while it is within 3 cm of its lowest height in the window and moves
  slower than 0.3 m/s horizontally, phases under 0.1 s merged into their neighbours (a kinematic
  rule, so it reads a clip and a rollout the same way);
- stride frequency (Hz): touchdowns (swing -> stance) per second of one foot, mean of the feet;
- duty factor: the share of time a foot is in stance, mean of the feet;
- foot clearance (m): the mean over swings of a foot's highest point above its stance height;
- joint-angle distance: the Wasserstein-1 distance between the policy's and the clip's distribution
  of each joint's angle, mean over the leg joints and over the arm joints (rad);
- cost of transport: mechanical work sum |τ q̇| dt over the policy's joints / (m g distance), the
  rollout only (a clip has no torques);
- velocity RMSE (m/s) of the planar base velocity against the command;
- yaw rate (rad/s), shown, not judged: its RMSE against the command's 0, and its sway, the RMS
  about its 1 s moving mean. The clip's sway is what a policy that walks exactly like it would add
  to `eval --success`'s yaw-rate RMSE.

"Closer to the reference" is |policy - clip| for the first three, the distance itself for the
joint angles (mean over all joints), and lower for the cost of transport (the clip's is not
measured). With two policies, the first (the candidate) is judged against the second at each speed:
closer on at least 4 of these 5 measures, and its velocity RMSE within 0.05 m/s of the second's
(issue 23). `--frame` draws, side by side, the clip and each policy at the first speed, filmed from
the side at four instants a quarter of the clip's stride apart.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco loads, as legged_rl does: --frame renders offscreen

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from legged_rl.eval.policy import Policy  # noqa: E402
from legged_rl.eval.robot import Robot, contract_model  # noqa: E402
from legged_rl.motion.cli import load_robot_clip  # noqa: E402
from legged_rl.motion.lookup import resample  # noqa: E402
from legged_rl.terms.quat import rotate_inverse  # noqa: E402

STANCE_HEIGHT_M = 0.03
STANCE_SPEED_MPS = 0.3
MIN_PHASE_S = 0.1
GRAVITY = 9.81


def stance_mask(foot_pos: np.ndarray, dt: float) -> np.ndarray:
    """(T, F) booleans from (T, F, 3) world foot positions: low and still, with phases shorter than
    `MIN_PHASE_S` merged into their neighbours (a foot shuffling at the threshold is not stepping)."""
    height = foot_pos[..., 2]
    low = height < height.min(axis=0) + STANCE_HEIGHT_M
    speed = np.linalg.norm(np.gradient(foot_pos[..., :2], dt, axis=0), axis=-1)
    stance = low & (speed < STANCE_SPEED_MPS)
    shortest = max(1, int(round(MIN_PHASE_S / dt)))
    for f in range(stance.shape[1]):
        stance[:, f] = _debounce(stance[:, f], shortest)
    return stance


def _debounce(mask: np.ndarray, shortest: int) -> np.ndarray:
    """`mask` with every run shorter than `shortest` steps (but the first and last) flipped."""
    out = mask.copy()
    edges = np.flatnonzero(np.diff(out.astype(int))) + 1
    bounds = [0, *edges.tolist(), len(out)]
    for a, b in zip(bounds[1:-2], bounds[2:-1], strict=True):
        if b - a < shortest:
            out[a:b] = not out[a]
    return out


def gait_measures(foot_pos: np.ndarray, dt: float) -> dict:
    """Stride frequency, duty factor and foot clearance of (T, F, 3) foot positions."""
    stance = stance_mask(foot_pos, dt)
    seconds = len(stance) * dt
    touchdowns = (~stance[:-1] & stance[1:]).sum(axis=0)
    clearances = []
    for f in range(stance.shape[1]):
        height = foot_pos[:, f, 2]
        floor = np.median(height[stance[:, f]]) if stance[:, f].any() else height.min()
        swing, start = [], None
        for t, on in enumerate(stance[:, f]):
            if not on and start is None:
                start = t
            if on and start is not None:
                swing.append(height[start:t].max() - floor)
                start = None
        clearances += swing
    return {
        "stride_frequency_hz": float(np.mean(touchdowns) / seconds),
        "duty_factor": float(stance.mean()),
        "foot_clearance_m": float(np.mean(clearances)) if clearances else 0.0,
    }


def sway_rms(signal: np.ndarray, dt: float, window_s: float = 1.0) -> float:
    """RMS of `signal` about its centred `window_s` moving mean: the part of a base velocity that
    swings within each stride, which no command asks for and a stride-averaged one would not see."""
    k = max(1, int(round(window_s / dt)))
    if len(signal) < k:
        raise ValueError(f"{len(signal)} samples is shorter than the {window_s} s window")
    mean = np.convolve(signal, np.ones(k) / k, mode="valid")
    start = (k - 1) // 2
    return float(np.sqrt(np.mean((signal[start : start + len(mean)] - mean) ** 2)))


def wasserstein_1d(a: np.ndarray, b: np.ndarray, quantiles: int = 200) -> float:
    """W1 between two 1-D empirical distributions: the mean gap between their quantile functions."""
    q = (np.arange(quantiles) + 0.5) / quantiles
    return float(np.mean(np.abs(np.quantile(a, q) - np.quantile(b, q))))


def joint_distances(policy_q: np.ndarray, clip_q: np.ndarray, names: list[str]) -> dict:
    """Per-joint W1 (rad) and their means over legs and arms (G1 names: hip, knee, ankle / shoulder,
    elbow, wrist)."""
    per_joint = {n: wasserstein_1d(policy_q[:, i], clip_q[:, i]) for i, n in enumerate(names)}
    legs = [v for n, v in per_joint.items() if any(k in n for k in ("hip", "knee", "ankle"))]
    arms = [v for n, v in per_joint.items() if any(k in n for k in ("shoulder", "elbow", "wrist"))]
    return {
        "joint_w1_legs_rad": float(np.mean(legs)) if legs else float("nan"),
        "joint_w1_arms_rad": float(np.mean(arms)) if arms else float("nan"),
        "joint_w1_mean_rad": float(np.mean(list(per_joint.values()))),
        "joint_w1_rad": per_joint,
    }


def walk(
    policy_path: Path, speed: float, seconds: float, settle: float, model: str | None, foot_bodies: list[str]
) -> dict:
    """Roll the policy out at (speed, 0, 0); its feet, joints, work and velocity error after `settle`."""
    policy = Policy(policy_path)
    c = policy.contract
    robot = Robot(c, model if model is not None else contract_model(c.target_model))
    feet = [mujoco.mj_name2id(robot.model, mujoco.mjtObj.mjOBJ_BODY, b) for b in foot_bodies]
    robot.reset()
    policy.reset()
    robot.command = np.array([speed, 0.0, 0.0])
    dt = c.control_dt_s
    sub_dt = dt / robot.substeps
    foot_pos, joint_pos, qpos, lin_err, yaw_rate, work = [], [], [], [], [], 0.0
    start_x, fell = None, False
    for step in range(int(round(seconds / dt))):
        robot.step(policy.act(policy.observe(robot.state()), step))
        if robot.fallen():
            fell = True
            break
        if step * dt < settle:
            continue
        if start_x is None:
            start_x = robot.base_position()[:2].copy()
        foot_pos.append(robot.data.xpos[feet].copy())
        joint_pos.append(robot.data.qpos[robot.joints.qpos_adr].copy())
        qpos.append(robot.data.qpos.copy())
        lin, yaw = robot.base_velocity()
        lin_err.append(float(np.sum((lin - robot.command[:2]) ** 2)))
        yaw_rate.append(yaw)
        work += float(np.sum(np.abs(robot.joint_torque() * robot.joint_velocity())) * sub_dt * robot.substeps)
    if fell or start_x is None:
        return {"fell": True}
    distance = float(np.linalg.norm(robot.base_position()[:2] - start_x))
    return {
        "fell": False,
        "foot_pos": np.array(foot_pos),
        "joint_pos": np.array(joint_pos),
        "qpos": np.array(qpos),
        "robot": robot,
        "joint_names": list(c.joint_names),
        "dt": dt,
        "lin_vel_rmse_mps": float(np.sqrt(np.mean(lin_err))),
        # The command's yaw rate is 0 here, so its RMSE is the yaw rate's RMS.
        "yaw_rate_rmse_radps": float(np.sqrt(np.mean(np.square(yaw_rate)))),
        "yaw_rate_sway_radps": sway_rms(np.array(yaw_rate), dt),
        "cost_of_transport": work / (robot.total_mass_kg() * GRAVITY * max(distance, 1e-6)),
        "distance_m": distance,
    }


def clip_reference(clip_path: str, fps: float, foot_bodies: list[str], joint_names: list[str]) -> dict:
    clip = resample(load_robot_clip(clip_path)[0], fps)
    feet = [clip.body_names.index(b) for b in foot_bodies]
    joints = [clip.joint_names.index(j) for j in joint_names]
    dt = 1.0 / fps
    speed = np.linalg.norm(clip.root_pos[-1, :2] - clip.root_pos[0, :2]) / ((clip.num_frames - 1) * dt)
    yaw_rate = rotate_inverse(clip.root_quat, clip.root_ang_vel)[:, 2]  # in the root's frame, as the robot's
    return {
        **gait_measures(clip.body_pos[:, feet], dt),
        "speed_mps": float(speed),
        "yaw_rate_sway_radps": sway_rms(yaw_rate, dt),
        "joint_pos": clip.joint_pos[:, joints],
        "clip": clip,
    }


MEASURES = (
    "stride_frequency_hz",
    "duty_factor",
    "foot_clearance_m",
    "joint_w1_mean_rad",
    "cost_of_transport",
)
"""The five gait measures of the verdict; the first three are compared to the clip's own value."""
MATCHED = MEASURES[:3]
MAX_RMSE_GAP_MPS = 0.05


def distance_to_reference(measure: str, row: dict, reference: dict) -> float:
    """How far a rollout is from the clip on one measure (lower is closer)."""
    if measure in MATCHED:
        return abs(row[measure] - reference[measure])
    return row[measure]


def judge(rows: list[dict], reference: dict, candidate: str, baseline: str) -> list[dict]:
    """Per speed: on which measures `candidate` is closer to the clip than `baseline`, and whether
    that is at least 4 of 5 with its velocity RMSE within `MAX_RMSE_GAP_MPS` of the baseline's."""
    verdicts = []
    for speed in sorted({r["speed_mps"] for r in rows}):
        a = next(r for r in rows if r["policy"] == candidate and r["speed_mps"] == speed)
        b = next(r for r in rows if r["policy"] == baseline and r["speed_mps"] == speed)
        if a["fell"] or b["fell"]:
            verdicts.append({"speed_mps": speed, "passed": not a["fell"], "note": "a policy fell"})
            continue
        closer = {
            m: distance_to_reference(m, a, reference) < distance_to_reference(m, b, reference)
            for m in MEASURES
        }
        rmse_gap = a["lin_vel_rmse_mps"] - b["lin_vel_rmse_mps"]
        wins = sum(closer.values())
        verdicts.append(
            {
                "speed_mps": speed,
                "closer": closer,
                "closer_count": wins,
                "lin_vel_rmse_gap_mps": rmse_gap,
                "passed": wins >= 4 and rmse_gap <= MAX_RMSE_GAP_MPS,
            }
        )
    return verdicts


def markdown(table: dict) -> str:
    """The table of docs/amp.md: the clip, then every policy at every speed, then the verdicts."""
    ref = table["reference"]
    lines = [
        "| rollout | speed (m/s) | stride (Hz) | duty | clearance (cm) | W1 legs / arms / all (rad) | CoT "
        "| lin RMSE (m/s) | yaw RMSE / sway (rad/s) |",
        "|---|---|---|---|---|---|---|---|---|",
        f"| clip | {ref['speed_mps']:.2f} | {ref['stride_frequency_hz']:.2f} | {ref['duty_factor']:.2f} | "
        f"{100 * ref['foot_clearance_m']:.1f} | 0 | - | - | - / {ref['yaw_rate_sway_radps']:.2f} |",
    ]
    for r in table["rows"]:
        if r["fell"]:
            lines.append(f"| {r['policy']} | {r['speed_mps']:.1f} | fell | | | | | | |")
            continue
        lines.append(
            f"| {r['policy']} | {r['speed_mps']:.1f} | {r['stride_frequency_hz']:.2f} "
            f"| {r['duty_factor']:.2f} | {100 * r['foot_clearance_m']:.1f} "
            f"| {r['joint_w1_legs_rad']:.3f} / {r['joint_w1_arms_rad']:.3f} / {r['joint_w1_mean_rad']:.3f} "
            f"| {r['cost_of_transport']:.2f} | {r['lin_vel_rmse_mps']:.3f} "
            f"| {r['yaw_rate_rmse_radps']:.2f} / {r['yaw_rate_sway_radps']:.2f} |"
        )
    for v in table.get("verdicts", []):
        if "closer" not in v:
            lines.append(f"\nAt {v['speed_mps']:.1f} m/s: {v['note']}.")
            continue
        which = ", ".join(m for m, c in v["closer"].items() if c) or "none"
        lines.append(
            f"\nAt {v['speed_mps']:.1f} m/s: {table['candidate']} closer on {v['closer_count']} of 5 "
            f"({which}); "
            f"lin RMSE {v['lin_vel_rmse_gap_mps']:+.3f} m/s against {table['baseline']}: "
            f"**{'passed' if v['passed'] else 'missed'}**."
        )
    return "\n".join(lines) + "\n"


FRAME_COLUMNS = 4
FRAME_SIZE = (320, 400)  # width, height of one picture


def side_frame(runs: dict[str, dict], reference: dict, out: Path) -> Path:
    """A PNG grid: a row for the clip and each policy, filmed from its left side at the same four
    instants (a quarter of the clip's stride apart, starting 1 s into the measured window)."""
    from matplotlib import image as mpimg

    from legged_rl.eval import hud
    from legged_rl.eval.video import VideoLook, render_model
    from legged_rl.motion import fk
    from legged_rl.terms.quat import yaw_angle

    first = next(iter(runs.values()))
    robot, dt = first["robot"], first["dt"]
    model = render_model(robot, VideoLook())
    width, height = FRAME_SIZE
    model.vis.global_.offwidth = max(int(model.vis.global_.offwidth), width)
    model.vis.global_.offheight = max(int(model.vis.global_.offheight), height)
    renderer = mujoco.Renderer(model, height, width)
    renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
    renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
    data = mujoco.MjData(model)
    quarter = 0.25 / reference["stride_frequency_hz"]
    steps = [int(round((1.0 + k * quarter) / dt)) for k in range(FRAME_COLUMNS)]

    clip = reference["clip"]
    jids = fk.joint_ids(model, clip.joint_names)
    clip_qpos = np.tile(model.qpos0, (clip.num_frames, 1))
    clip_qpos[:, robot.root_qpos : robot.root_qpos + 3] = clip.root_pos
    clip_qpos[:, robot.root_qpos + 3 : robot.root_qpos + 7] = clip.root_quat
    clip_qpos[:, model.jnt_qposadr[jids]] = clip.joint_pos
    rows = {"clip": clip_qpos} | {name: run["qpos"] for name, run in runs.items()}

    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_FREE
    camera.distance, camera.elevation = 2.6, -8.0
    picture_rows = []
    try:
        for name, qpos in rows.items():
            pictures = []
            for step in steps:
                data.qpos[:] = qpos[min(step, len(qpos) - 1)]
                mujoco.mj_forward(model, data)
                base = data.qpos[robot.root_qpos : robot.root_qpos + 3]
                camera.lookat[:] = [base[0], base[1], 0.55]
                heading = float(yaw_angle(data.qpos[robot.root_qpos + 3 : robot.root_qpos + 7]))
                camera.azimuth = np.degrees(heading) + 90.0  # from the robot's left
                renderer.update_scene(data, camera=camera)
                picture = np.array(renderer.render())
                label = name.replace("_", " ")  # the HUD font has no underscore
                hud.draw_text(picture, f"{label} t+{(step - steps[0]) * dt:.2f}s", 8, 8)
                pictures.append(picture)
            picture_rows.append(np.concatenate(pictures, axis=1))
    finally:
        renderer.close()
    out.parent.mkdir(parents=True, exist_ok=True)
    mpimg.imsave(out, np.concatenate(picture_rows, axis=0))
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("policies", nargs="+", help="NAME=POLICY.onnx")
    parser.add_argument("--clip", required=True)
    parser.add_argument("--speeds", type=float, nargs="+", default=[0.5, 1.0])
    parser.add_argument("--seconds", type=float, default=12.0)
    parser.add_argument("--settle", type=float, default=2.0)
    parser.add_argument("--model", default=None, help="MJCF to walk on (default: each contract's target)")
    parser.add_argument("--feet", nargs="+", default=["left_ankle_roll_link", "right_ankle_roll_link"])
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument("--markdown", type=Path, default=None, help="write the table here")
    parser.add_argument("--frame", type=Path, default=None, help="side-by-side PNG at the first speed")
    args = parser.parse_args(argv)
    named = [p.split("=", 1) for p in args.policies]
    if any(len(n) != 2 for n in named):
        parser.error("policies are NAME=POLICY.onnx")

    first = Policy(Path(named[0][1])).contract
    ref = clip_reference(args.clip, 1.0 / first.control_dt_s, args.feet, list(first.joint_names))
    shown_ref = {k: v for k, v in ref.items() if k not in ("joint_pos", "clip")}
    table: dict = {"clip": args.clip, "reference": shown_ref, "rows": []}
    print(f"reference {args.clip}: {json.dumps(shown_ref)}")
    framed = {}
    for name, path in named:
        for speed in args.speeds:
            run = walk(Path(path), speed, args.seconds, args.settle, args.model, args.feet)
            row: dict = {"policy": name, "path": path, "speed_mps": speed, "fell": run["fell"]}
            if not run["fell"]:
                row |= gait_measures(run["foot_pos"], run["dt"])
                row |= joint_distances(run["joint_pos"], ref["joint_pos"], run["joint_names"])
                measured = ("lin_vel_rmse_mps", "yaw_rate_rmse_radps", "yaw_rate_sway_radps")
                row |= {k: run[k] for k in (*measured, "cost_of_transport", "distance_m")}
                if speed == args.speeds[0]:
                    framed[name] = run
            table["rows"].append(row)
            shown = {k: round(v, 3) for k, v in row.items() if isinstance(v, float)}
            print(f"{name} at {speed} m/s: {'FELL' if run['fell'] else json.dumps(shown)}")
    if len(named) >= 2:
        table["candidate"], table["baseline"] = named[0][0], named[1][0]
        table["verdicts"] = judge(table["rows"], ref, named[0][0], named[1][0])
    text = markdown(table)
    print(text)
    if args.markdown is not None:
        args.markdown.write_text(text)
    if args.json is not None:
        args.json.write_text(json.dumps(table, indent=2) + "\n")
    if args.frame is not None:
        print(f"frame: {side_frame(framed, ref, args.frame)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
