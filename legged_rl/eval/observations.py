"""Observation terms for one MuJoCo MjData (no torch).

The deployable terms are the training env's own (`legged_rl.terms.observations`, run here on
numpy), and so are the privileged ones a teacher or an FB backward map reads
(`legged_rl.terms.privileged`, so a teacher can be scored in sim2sim too): `RobotState` gives them
the state attributes they read.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from legged_rl.terms import observations as shared
from legged_rl.terms import privileged


@dataclass
class MotionFrame:
    """A tracker's reference at this step and the robot's anchor: what the shared motion terms read
    as `RobotState.motion` (the motion schedule sets it every step: `eval/motion.py`)."""

    ref_joint_pos: np.ndarray
    ref_joint_vel: np.ndarray
    ref_anchor_pos_w: np.ndarray
    ref_anchor_quat_w: np.ndarray
    robot_anchor_pos_w: np.ndarray
    robot_anchor_quat_w: np.ndarray


def first_motion_frame(params: dict) -> MotionFrame:
    """A `motion` command's first reference frame with the robot's anchor on it: what a robot starts
    with, and what the contract's term sizes are checked with."""
    ref = params["reference"]
    joint_pos, joint_vel = (np.asarray(ref[k][0], dtype=np.float64) for k in ("joint_pos", "joint_vel"))
    anchor_pos = np.asarray(ref["body_pos"][0][0], dtype=np.float64)
    anchor_quat = np.asarray(ref["body_quat"][0][0], dtype=np.float64)
    return MotionFrame(joint_pos, joint_vel, anchor_pos, anchor_quat, anchor_pos, anchor_quat)


@dataclass
class WindowFrame(MotionFrame):
    """A `motion_window` tracker's reference: the current frame (what the scorer and the `motion`
    terms read) plus the K window frames the window terms read, each (K, ...) in the world frame."""

    window_joint_pos: np.ndarray = None
    window_anchor_pos_w: np.ndarray = None
    window_anchor_quat_w: np.ndarray = None
    window_root_quat_w: np.ndarray = None
    window_root_lin_vel_w: np.ndarray = None
    window_root_ang_vel_w: np.ndarray = None


def window_frame(
    reference: dict, now: int, frames: np.ndarray, robot_anchor_pos: np.ndarray, robot_anchor_quat: np.ndarray
) -> WindowFrame:
    """The reference at frame `now` with the window of frames `frames` (K,) (indices, already held at
    the clip's last frame), and the robot's anchor pose; `reference` holds (T, ...) arrays by the
    names of `legged_rl/contract/motion.py:REFERENCE_FIELDS`."""
    return WindowFrame(
        reference["joint_pos"][now],
        reference["joint_vel"][now],
        reference["body_pos"][now, 0],
        reference["body_quat"][now, 0],
        robot_anchor_pos,
        robot_anchor_quat,
        window_joint_pos=reference["joint_pos"][frames],
        window_anchor_pos_w=reference["body_pos"][frames, 0],
        window_anchor_quat_w=reference["body_quat"][frames, 0],
        window_root_quat_w=reference["root_quat"][frames],
        window_root_lin_vel_w=reference["root_lin_vel"][frames],
        window_root_ang_vel_w=reference["root_ang_vel"][frames],
    )


def first_command_frame(kind: str, params: dict) -> MotionFrame | None:
    """What a robot of command kind `kind` starts with as its `motion` (the reference's first frame,
    the robot's anchor on it), and what the contract's term sizes are checked with; None for a
    kind without a reference."""
    if kind == "motion":
        return first_motion_frame(params)
    if kind == "motion_window":
        reference = {k: np.asarray(v, dtype=np.float64) for k, v in params["reference"].items()}
        frames = np.minimum(np.asarray(params["window"]["offsets"]), len(reference["root_pos"]) - 1)
        anchor_pos, anchor_quat = reference["body_pos"][0, 0], reference["body_quat"][0, 0]
        return window_frame(reference, 0, frames, anchor_pos, anchor_quat)
    return None


@dataclass
class RobotState:
    """One robot's state as the shared terms read it (see `legged_rl.terms.observations`): root
    pose/velocity, mapped joints, the command or motion reference, last action, episode time."""

    qpos: np.ndarray
    qvel: np.ndarray
    root_qpos: int
    root_dof: int
    joint_qpos_adr: np.ndarray
    joint_dof_adr: np.ndarray
    default_joint_pos: np.ndarray
    command: np.ndarray
    last_action: np.ndarray
    time_s: float = 0.0
    """Time since the episode started (the stride clock counts from it)."""
    gait_period_s: float = 1.0
    motion: MotionFrame | None = None
    """A tracker's motion reference at this step (None for the other kinds)."""
    # What a privileged (teacher) policy also reads; None for a deployable policy.
    foot_forces: np.ndarray | None = None
    """Normal contact force on each foot body, N."""
    contact_threshold_n: float = 1.0
    scan_points: np.ndarray | None = None
    """(P, 2) height-scan points in the base's yaw frame."""
    scan_offset_m: float = 0.0
    ground_height: Callable[[np.ndarray], np.ndarray] = field(default=lambda xy: np.zeros(xy.shape[:-1]))
    """Terrain height at (..., 2) world points (the evaluator's robot gives its terrain's; default:
    flat at 0)."""
    hand_pos: np.ndarray | None = None
    """(H, 3) world positions of the contract's `backward.hand_sites`, m (None where it has none)."""
    # The elevation map's rays (`eval/height_map.py`), for a policy whose contract has a `height_map`.
    map_surface_z: np.ndarray | None = None
    map_hit: np.ndarray | None = None
    map_offset_m: float = 0.0
    map_fill_m: float = 0.0

    @property
    def base_quat(self) -> np.ndarray:
        return self.qpos[self.root_qpos + 3 : self.root_qpos + 7]

    @property
    def base_ang_vel(self) -> np.ndarray:
        return self.qvel[self.root_dof + 3 : self.root_dof + 6]

    @property
    def base_pos(self) -> np.ndarray:
        return self.qpos[self.root_qpos : self.root_qpos + 3]

    @property
    def base_lin_vel_w(self) -> np.ndarray:
        """(3,) the base's linear velocity in the world frame (a free joint's linear qvel is)."""
        return self.qvel[self.root_dof : self.root_dof + 3]

    @property
    def joint_pos(self) -> np.ndarray:
        return self.qpos[self.joint_qpos_adr]

    @property
    def joint_vel(self) -> np.ndarray:
        return self.qvel[self.joint_dof_adr]

    @property
    def velocity_command(self) -> np.ndarray:
        return self.command

    @property
    def episode_time_s(self) -> np.ndarray:
        return np.asarray(self.time_s, dtype=np.float64)


TERMS: dict[str, Callable[[RobotState], np.ndarray]] = dict(shared.TERMS)
"""The deployable terms, shared with the training env."""
projected_gravity = shared.projected_gravity


# The privileged truths, shared with the training env (`legged_rl.terms.privileged`).
base_lin_vel = privileged.base_lin_vel
base_height = privileged.base_height
hand_height = privileged.hand_height
foot_contact = privileged.foot_contact
height_scan = privileged.height_scan


TRUTH_TERMS: dict[str, Callable[[RobotState], np.ndarray]] = {"base_lin_vel": base_lin_vel}
"""Simulator state a policy may estimate (the contract's `estimates`)."""

PRIVILEGED_TERMS: dict[str, Callable[[RobotState], np.ndarray]] = {
    "base_lin_vel": base_lin_vel,
    "foot_contact": foot_contact,
    "height_scan": height_scan,
}
"""Simulator truths a teacher policy reads; the evaluator computes them to score a teacher."""

BACKWARD_TERMS: dict[str, Callable[[RobotState], np.ndarray]] = {
    **{name: TERMS[name] for name in ("base_ang_vel", "projected_gravity", "joint_pos_rel", "joint_vel")},
    "base_lin_vel": base_lin_vel,
    "base_height": base_height,
    "hand_height": hand_height,
}
"""What an FB policy's backward map B may read (its contract's `backward.observation`), and so
what its prompts are scored on: the MuJoCo state alone, no command."""

ALL_TERMS = {**TERMS, **PRIVILEGED_TERMS, **BACKWARD_TERMS}


def build_observation(terms: list[dict], state: RobotState) -> np.ndarray:
    """Concatenate `clip(raw * scale)` per contract term; float32 like the training env's output."""
    parts = []
    for term in terms:
        value = np.asarray(ALL_TERMS[term["name"]](state), dtype=np.float64)
        parts.append(np.clip(value * term["scale"], -term["clip"], term["clip"]))
    return np.concatenate(parts).astype(np.float32)
