"""The `motion` command kind in the evaluator: a tracker plays the reference embedded in its
contract, and is scored on how closely its bodies follow it (its contract part, the block's checks:
`legged_rl/contract/motion.py`).

The contract's `command.params` carry the reference at the control rate (`reference`: root pose and
velocity, joint positions and velocities in the policy's joint order, and the world poses of the
tracked bodies, anchor first), the anchor and tracked bodies by name, and the tracking-failure
limits of training. An episode starts on the reference's first frame (with seeded noise on the
joints), runs to the clip's end or the first tracking failure, and reports:

- `success`: no tracking failure over the whole clip (anchor height or tilt, or an end effector's
  height, off the reference's by more than the training limits);
- `mpjpe_anchor_mm`: mean over steps and tracked bodies of the body-position error with both
  skeletons expressed in their own anchor body's frame (pose error, blind to global drift);
- `mpjpe_global_mm`: the same in the world frame;
- `joint_error_rad`: mean absolute joint-angle error;
- `root_drift_m`: horizontal distance of the root from the reference's at the episode's end;
- for an episode that failed, `lost_at_s`, `lost_test`, `lost_cause` and `lost_detail`: when the
  clip was lost, which test failed, and why (`eval/motion_loss.py`).

As in training, the state after control step t is compared with reference frame t, the frame the
policy observed when it acted (the env advances the reference after scoring the step): the
schedule and the scorer read the rollout's one step index, the last frame held. numpy only.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from legged_rl.contract.motion import REFERENCE_FIELDS
from legged_rl.contract.rules import ContractError
from legged_rl.eval.motion_loss import NO_LOSS, LossExplainer
from legged_rl.eval.observations import MotionFrame
from legged_rl.eval.schedules import CommandSchedule
from legged_rl.eval.scorers import Scorer
from legged_rl.terms.observations import rotate_inverse

if TYPE_CHECKING:
    from legged_rl.eval.episode import Episode
    from legged_rl.eval.robot import Robot


def params_with_clip(params: dict, clip_path: str | Path, joint_names: list[str]) -> dict:
    """`params` with the reference replaced by another clip's (`eval --motion CLIP`), resampled to
    the policy's rate; its tracked bodies, limits (and a `motion_window` policy's window) stay the
    policy's. A clip too short to track is refused in one line."""
    from legged_rl.motion.cli import load_robot_clip
    from legged_rl.motion.lookup import resample

    clip = resample(load_robot_clip(clip_path)[0], params["fps"])
    if clip.num_frames < 2:  # both tracker kinds step from one frame to the next
        raise ContractError(
            f"motion {clip_path} is {clip.num_frames} control step(s) long at {params['fps']:g} fps;"
            " a tracker needs 2"
        )
    missing = sorted(set(joint_names) - set(clip.joint_names))
    absent = sorted(set(params["body_names"]) - set(clip.body_names))
    if missing or absent:
        raise ContractError(f"motion {clip_path} lacks the policy's joints {missing} or bodies {absent}")
    joints = [clip.joint_names.index(j) for j in joint_names]
    bodies = [clip.body_names.index(b) for b in params["body_names"]]
    reference = {
        "root_pos": clip.root_pos,
        "root_quat": clip.root_quat,
        "root_lin_vel": clip.root_lin_vel,
        "root_ang_vel": clip.root_ang_vel,
        "joint_pos": clip.joint_pos[:, joints],
        "joint_vel": clip.joint_vel[:, joints],
        "body_pos": clip.body_pos[:, bodies],
        "body_quat": clip.body_quat[:, bodies],
    }
    header = {k: clip.header.get(k, "") for k in ("source", "licence", "attribution", "made_by")}
    return {**params, "clip": header, "reference": {k: np.asarray(v).tolist() for k, v in reference.items()}}


class Reference:
    """The embedded reference as arrays (T, ...), built once from the params."""

    def __init__(self, params: dict) -> None:
        ref = params["reference"]
        for name in REFERENCE_FIELDS:
            setattr(self, name, np.asarray(ref[name], dtype=np.float64))
        self.num_frames = len(self.root_pos)
        self.body_names = list(params["body_names"])
        self.end_effectors = [self.body_names.index(b) for b in params["end_effector_bodies"]]

    def frame_at(self, step: int) -> int:
        """The frame of control step `step`: one frame per step from frame 0, the last one held."""
        return min(step, self.num_frames - 1)


def _body_ids(robot: Robot, names: list[str]) -> np.ndarray:
    ids = [mujoco.mj_name2id(robot.model, mujoco.mjtObj.mjOBJ_BODY, n) for n in names]
    if -1 in ids:
        raise ContractError(
            f"{robot.model_path} lacks tracked bodies {[n for n, i in zip(names, ids, strict=True) if i < 0]}"
        )
    return np.array(ids)


class MotionSchedule(CommandSchedule):
    """Step through the reference one frame per control step, from its first frame."""

    joint_noise_rad = 0.02
    """Half-width of the seeded uniform noise on the start pose's joint angles."""

    def __init__(self, params: dict, control_dt_s: float, rng: np.random.Generator) -> None:
        if abs(params["fps"] * control_dt_s - 1.0) > 1e-6:
            raise ContractError(f"motion reference at {params['fps']} fps, policy at {1 / control_dt_s} Hz")
        self.params, self.rng = params, rng
        self.ref = Reference(params)
        self.frame = 0
        self.failed = False
        self._bodies: np.ndarray | None = None
        self.num_steps = self.ref.num_frames
        """An episode plays the whole clip (the evaluator's `duration_s` does not apply)."""

    def episode_steps(self, duration_steps: int) -> int:
        return self.num_steps

    def bodies(self, robot: Robot) -> np.ndarray:
        if self._bodies is None:
            self._bodies = _body_ids(robot, self.ref.body_names)
        return self._bodies

    def reset(self, robot: Robot, episode: int) -> None:
        """Put the robot on the reference's first frame (free-joint angular velocity in its body frame)."""
        ref, d = self.ref, robot.data
        r, v = robot.root_qpos, robot.root_dof
        d.qpos[r : r + 3] = ref.root_pos[0]
        d.qpos[r + 3 : r + 7] = ref.root_quat[0]
        noise = self.rng.uniform(-1.0, 1.0, len(robot.joints.qpos_adr)) * self.joint_noise_rad
        d.qpos[robot.joints.qpos_adr] = ref.joint_pos[0] + noise
        d.qvel[:] = 0.0
        d.qvel[v : v + 3] = ref.root_lin_vel[0]
        d.qvel[v + 3 : v + 6] = rotate_inverse(ref.root_quat[0], ref.root_ang_vel[0])
        d.qvel[robot.joints.dof_adr] = ref.joint_vel[0]
        mujoco.mj_forward(robot.model, d)
        self.frame, self.failed = 0, False
        robot.motion = self.frame_state(robot)

    def frame_state(self, robot: Robot) -> MotionFrame:
        ref, k, anchor = self.ref, self.frame, self.bodies(robot)[0]
        return MotionFrame(
            ref.joint_pos[k],
            ref.joint_vel[k],
            ref.body_pos[k, 0],
            ref.body_quat[k, 0],
            robot.data.xpos[anchor].copy(),
            robot.data.xquat[anchor].copy(),
        )

    def command(self, step: int, robot: Robot) -> np.ndarray:
        self.frame = self.ref.frame_at(step)
        robot.motion = self.frame_state(robot)
        return np.array([float(self.frame)])

    def done(self, robot: Robot) -> bool:
        """The clip's last frame was played, or the robot failed to track it."""
        self.failed = self.failed or tracking_failed(
            self.params, self.ref, self.frame, robot, self.bodies(robot)
        )
        return self.failed or self.frame >= self.ref.num_frames - 1

    def log_fields(self, command: np.ndarray, step: int) -> dict:
        return {"frame": int(command[0])}

    def reference_qpos(self, robot: Robot, beside_m: float = 1.0) -> np.ndarray:
        """The robot's qpos posed as the reference at the current frame, `beside_m` to its left:
        the translucent reference of the eval video."""
        ref, k = self.ref, self.frame
        qpos = robot.data.qpos.copy()
        r = robot.root_qpos
        qpos[r : r + 3] = ref.root_pos[k] + np.array([0.0, beside_m, 0.0])
        qpos[r + 3 : r + 7] = ref.root_quat[k]
        qpos[robot.joints.qpos_adr] = ref.joint_pos[k]
        return qpos


def tracking_failure(params: dict, ref: Reference, k: int, robot: Robot, bodies: np.ndarray) -> str | None:
    """Training's termination test: which of the anchor's height or tilt, or an end effector's
    height, is off the reference's by more than its limit (None while none is)."""
    pos, anchor_quat = robot.data.xpos[bodies], robot.data.xquat[bodies[0]]
    if abs(pos[0, 2] - ref.body_pos[k, 0, 2]) > params["anchor_height_limit_m"]:
        return "anchor height"
    down = np.array([0.0, 0.0, -1.0])
    gravity_z = rotate_inverse(anchor_quat, down)[2]
    ref_gravity_z = rotate_inverse(ref.body_quat[k, 0], down)[2]
    if abs(gravity_z - ref_gravity_z) > params["anchor_gravity_limit"]:
        return "anchor tilt"
    ee = ref.end_effectors
    off = np.abs(pos[ee, 2] - ref.body_pos[k, ee, 2]) > params["end_effector_height_limit_m"]
    return f"{ref.body_names[ee[int(np.argmax(off))]]} height" if np.any(off) else None


def tracking_failed(params: dict, ref: Reference, k: int, robot: Robot, bodies: np.ndarray) -> bool:
    return tracking_failure(params, ref, k, robot, bodies) is not None


def anchor_frame_positions(body_pos: np.ndarray, anchor_quat: np.ndarray) -> np.ndarray:
    """(B, 3) body positions relative to body 0 (the anchor), in the anchor's frame."""
    rel = body_pos - body_pos[0]
    return rotate_inverse(np.broadcast_to(anchor_quat, (len(rel), 4)), rel)


class MotionScorer(Scorer):
    """The `motion` kind's tracking errors (see the module docstring)."""

    def __init__(self, params: dict) -> None:
        self.params = params
        self.ref = Reference(params)
        self.schedule: MotionSchedule | None = None
        self.explainer: LossExplainer | None = None

    def reset(self, robot: Robot) -> None:
        self.anchor_err, self.global_err, self.joint_err = [], [], []
        self.last_frame = 0
        self.bodies = _body_ids(robot, self.ref.body_names)
        self.failed = False
        self.loss = dict(NO_LOSS)
        self.explainer = self.explainer or LossExplainer(robot, self.ref, 1.0 / self.params["fps"])

    def after_step(self, robot: Robot, step: int) -> None:
        k = self.ref.frame_at(step)  # the frame this step's action saw
        ref, d = self.ref, robot.data
        pos = d.xpos[self.bodies]
        ref_pos = ref.body_pos[k]
        local = anchor_frame_positions(pos, d.xquat[self.bodies[0]])
        ref_local = anchor_frame_positions(ref_pos, ref.body_quat[k, 0])
        self.anchor_err.append(float(np.mean(np.linalg.norm(local - ref_local, axis=-1))))
        self.global_err.append(float(np.mean(np.linalg.norm(pos - ref_pos, axis=-1))))
        q = d.qpos[robot.joints.qpos_adr]
        self.joint_err.append(float(np.mean(np.abs(q - ref.joint_pos[k]))))
        test = None if self.failed else tracking_failure(self.params, ref, k, robot, self.bodies)
        if test is not None:
            self.failed = True
            self.loss = self.explainer.account(k, test)
        self.last_frame = k
        root = d.qpos[robot.root_qpos : robot.root_qpos + 2]
        self.drift = float(np.linalg.norm(root - ref.root_pos[k, :2]))

    def score(self, episode: Episode) -> dict:
        completed = self.last_frame >= self.ref.num_frames - 1
        success = bool(completed and not self.failed and episode.outcome != "fell")
        if not success and self.loss["lost_test"] is None:  # fell before any tracking test fired
            self.loss = self.explainer.account(self.last_frame, "fall")
        return {
            "success": success,
            "frames_tracked": self.last_frame + 1,
            "mpjpe_anchor_mm": 1000.0 * float(np.mean(self.anchor_err)),
            "mpjpe_global_mm": 1000.0 * float(np.mean(self.global_err)),
            "joint_error_rad": float(np.mean(self.joint_err)),
            "root_drift_m": self.drift,
            **self.loss,
        }

    def summarise(self, episodes: list[dict]) -> dict:
        keys = ("mpjpe_anchor_mm", "mpjpe_global_mm", "joint_error_rad", "root_drift_m", "frames_tracked")
        summary = {k: float(np.mean([e[k] for e in episodes])) for k in keys}
        summary["successes"] = int(sum(e["success"] for e in episodes))
        summary["success"] = summary["successes"] == len(episodes)
        summary["clip_frames"] = self.ref.num_frames
        return summary
