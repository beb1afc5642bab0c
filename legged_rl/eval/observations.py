"""Numpy twins of the observation terms, for one MuJoCo MjData (no torch).

Same names and meanings as `legged_rl.envs.observations`: every deployable term, and the privileged
ones a teacher policy reads (so a teacher can be scored in sim2sim too); tests hold them equal.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np


def rotate_inverse(quat: np.ndarray, vec: np.ndarray) -> np.ndarray:
    """Express a world-frame vector in the frame of unit quaternion `quat` (w, x, y, z)."""
    w, u = quat[0], quat[1:]
    return vec * (2.0 * w * w - 1.0) - 2.0 * w * np.cross(u, vec) + 2.0 * u * np.dot(u, vec)


@dataclass
class RobotState:
    """What the deployable terms read: root pose/velocity, mapped joints, command, last action."""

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
    # What a privileged (teacher) policy also reads; None for a deployable policy.
    foot_forces: np.ndarray | None = None
    """Normal contact force on each foot body, N."""
    contact_threshold_n: float = 1.0
    scan_points: np.ndarray | None = None
    """(P, 2) height-scan points in the base's yaw frame."""
    scan_offset_m: float = 0.0
    ground_height: Callable[[np.ndarray], np.ndarray] | None = None
    """Terrain height at (..., 2) world points."""

    @property
    def base_quat(self) -> np.ndarray:
        return self.qpos[self.root_qpos + 3 : self.root_qpos + 7]


def base_ang_vel(s: RobotState) -> np.ndarray:
    return s.qvel[s.root_dof + 3 : s.root_dof + 6]


def projected_gravity(s: RobotState) -> np.ndarray:
    return rotate_inverse(s.base_quat, np.array([0.0, 0.0, -1.0]))


def velocity_command(s: RobotState) -> np.ndarray:
    return s.command


def joint_pos_rel(s: RobotState) -> np.ndarray:
    return s.qpos[s.joint_qpos_adr] - s.default_joint_pos


def joint_vel(s: RobotState) -> np.ndarray:
    return s.qvel[s.joint_dof_adr]


def last_action(s: RobotState) -> np.ndarray:
    return s.last_action


def gait_phase(s: RobotState) -> np.ndarray:
    angle = 2.0 * np.pi * np.remainder(s.time_s / s.gait_period_s, 1.0)
    return np.array([np.sin(angle), np.cos(angle)])


TERMS: dict[str, Callable[[RobotState], np.ndarray]] = {
    "base_ang_vel": base_ang_vel,
    "projected_gravity": projected_gravity,
    "velocity_command": velocity_command,
    "joint_pos_rel": joint_pos_rel,
    "joint_vel": joint_vel,
    "last_action": last_action,
    "gait_phase": gait_phase,
}


def base_lin_vel(s: RobotState) -> np.ndarray:
    """Not deployable: the simulator's truth a policy's velocity estimate is scored against."""
    return rotate_inverse(s.base_quat, s.qvel[s.root_dof : s.root_dof + 3])


def foot_contact(s: RobotState) -> np.ndarray:
    return (s.foot_forces > s.contact_threshold_n).astype(np.float64)


def height_scan(s: RobotState) -> np.ndarray:
    """Base height above the terrain at yaw-aligned points around the base, minus the offset."""
    w, x, y, z = s.base_quat
    yaw = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    cos, sin = np.cos(yaw), np.sin(yaw)
    base = s.qpos[s.root_qpos : s.root_qpos + 3]
    px, py = s.scan_points[:, 0], s.scan_points[:, 1]
    world = np.stack([base[0] + cos * px - sin * py, base[1] + sin * px + cos * py], axis=-1)
    return base[2] - s.ground_height(world) - s.scan_offset_m


TRUTH_TERMS: dict[str, Callable[[RobotState], np.ndarray]] = {"base_lin_vel": base_lin_vel}
"""Simulator state a policy may estimate (the contract's `estimates`)."""

PRIVILEGED_TERMS: dict[str, Callable[[RobotState], np.ndarray]] = {
    "base_lin_vel": base_lin_vel,
    "foot_contact": foot_contact,
    "height_scan": height_scan,
}
"""Simulator truths a teacher policy reads; the evaluator computes them to score a teacher."""

ALL_TERMS = {**TERMS, **PRIVILEGED_TERMS}


def build_observation(terms: list[dict], state: RobotState) -> np.ndarray:
    """Concatenate `clip(raw * scale)` per contract term; float32 like the training env's output."""
    parts = []
    for term in terms:
        value = np.asarray(ALL_TERMS[term["name"]](state), dtype=np.float64)
        parts.append(np.clip(value * term["scale"], -term["clip"], term["clip"]))
    return np.concatenate(parts).astype(np.float32)
