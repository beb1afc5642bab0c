"""Gait against a reference clip: velocity policies walking at fixed forward commands in sim2sim,
measured the same way as the clip (issue 23: AMP against a task-only policy).

    python scripts/amp_gait.py amp=A.onnx task_only=B.onnx --clip assets/motions/g1/deepmimic_walk.npz
        [--speeds 0.5 1.0] [--seconds 12] [--settle 2] [--model MJCF] [--json OUT.json]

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
- velocity RMSE (m/s) of the planar base velocity against the command.

"Closer to the reference" is |policy - clip| for the first three, the distance itself for the
joint angles, and lower for the cost of transport (the clip's is not measured).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import mujoco
import numpy as np

from legged_rl.eval.policy import Policy
from legged_rl.eval.robot import Robot, contract_model
from legged_rl.motion.cli import load_robot_clip
from legged_rl.motion.lookup import resample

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
    foot_pos, joint_pos, lin_err, work = [], [], [], 0.0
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
        lin, _ = robot.base_velocity()
        lin_err.append(float(np.sum((lin - robot.command[:2]) ** 2)))
        work += float(np.sum(np.abs(robot.joint_torque() * robot.joint_velocity())) * sub_dt * robot.substeps)
    if fell or start_x is None:
        return {"fell": True}
    distance = float(np.linalg.norm(robot.base_position()[:2] - start_x))
    return {
        "fell": False,
        "foot_pos": np.array(foot_pos),
        "joint_pos": np.array(joint_pos),
        "joint_names": list(c.joint_names),
        "dt": dt,
        "lin_vel_rmse_mps": float(np.sqrt(np.mean(lin_err))),
        "cost_of_transport": work / (robot.total_mass_kg() * GRAVITY * max(distance, 1e-6)),
        "distance_m": distance,
    }


def clip_reference(clip_path: str, fps: float, foot_bodies: list[str], joint_names: list[str]) -> dict:
    clip = resample(load_robot_clip(clip_path)[0], fps)
    feet = [clip.body_names.index(b) for b in foot_bodies]
    joints = [clip.joint_names.index(j) for j in joint_names]
    dt = 1.0 / fps
    speed = np.linalg.norm(clip.root_pos[-1, :2] - clip.root_pos[0, :2]) / ((clip.num_frames - 1) * dt)
    return {
        **gait_measures(clip.body_pos[:, feet], dt),
        "speed_mps": float(speed),
        "joint_pos": clip.joint_pos[:, joints],
    }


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
    args = parser.parse_args(argv)
    named = [p.split("=", 1) for p in args.policies]
    if any(len(n) != 2 for n in named):
        parser.error("policies are NAME=POLICY.onnx")

    first = Policy(Path(named[0][1])).contract
    ref = clip_reference(args.clip, 1.0 / first.control_dt_s, args.feet, list(first.joint_names))
    table = {"clip": args.clip, "reference": {k: v for k, v in ref.items() if k != "joint_pos"}, "rows": []}
    print(f"reference {args.clip}: {json.dumps(table['reference'])}")
    for name, path in named:
        for speed in args.speeds:
            run = walk(Path(path), speed, args.seconds, args.settle, args.model, args.feet)
            row: dict = {"policy": name, "path": path, "speed_mps": speed, "fell": run["fell"]}
            if not run["fell"]:
                row |= gait_measures(run["foot_pos"], run["dt"])
                row |= joint_distances(run["joint_pos"], ref["joint_pos"], run["joint_names"])
                row |= {k: run[k] for k in ("lin_vel_rmse_mps", "cost_of_transport", "distance_m")}
            table["rows"].append(row)
            shown = {k: round(v, 3) for k, v in row.items() if isinstance(v, float)}
            print(f"{name} at {speed} m/s: {'FELL' if run['fell'] else json.dumps(shown)}")
    if args.json is not None:
        args.json.write_text(json.dumps(table, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
