"""AMP's expert data: the `amp` observation group computed from motion clips, as (s, s') rows.

A clip frame is a state the observation terms can read (`ClipState`: the base pose and velocities,
the joints, the key bodies' world positions from the clip's own FK), so each expert row comes from
the very term functions that give the env's `amp` group, not from a second implementation of them.
Rows are the clip at the control rate, two consecutive frames side by side (oldest first, the
layout of the env's `amp_history`), never across two clips.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from legged_rl.config import ObsTerm
from legged_rl.errors import UserError
from legged_rl.motion.cli import load_robot_clip
from legged_rl.motion.clip import MotionClip
from legged_rl.motion.lookup import resample
from legged_rl.terms import privileged
from legged_rl.terms.observations import TERMS
from legged_rl.terms.quat import rotate_inverse

MOTION_TERMS = (
    "base_height",
    "base_tangent_normal",
    "base_lin_vel",
    "base_ang_vel",
    "projected_gravity",
    "joint_pos_rel",
    "joint_vel",
    "key_body_pos_b",
)
"""The terms a clip frame can give (an `amp` group may use only these): nothing in them needs an
action, a command or a contact sensor."""


class ClipState:
    """Every frame of a clip under the names the observation terms read, as (T, ...) float64 tensors:
    base_pos, base_quat (w x y z), base_lin_vel_w (world), base_ang_vel (base frame, as the free
    joint's qvel), joint_pos and joint_vel in the robot's joint order, default_joint_pos (J,), and
    key_body_pos_w (T, K, 3). The clip's floor is flat at z = 0."""

    def __init__(
        self,
        clip: MotionClip,
        joint_names: list[str],
        default_joint_pos: torch.Tensor,
        key_bodies: list[str],
        source: str,
    ) -> None:
        missing = [j for j in joint_names if j not in clip.joint_names]
        if missing:
            shown = ", ".join(missing[:3]) + (", ..." if len(missing) > 3 else "")
            raise UserError(
                f"motion clip {source} is not of this robot: it lacks {len(missing)} of its"
                f" {len(joint_names)} joints ({shown})"
            )
        unknown = [b for b in key_bodies if b not in clip.body_names]
        if unknown:
            raise UserError(f"motion clip {source} has no bodies {unknown} (task.key_bodies)")
        joints = [clip.joint_names.index(j) for j in joint_names]
        bodies = [clip.body_names.index(b) for b in key_bodies]

        def tensor(array: np.ndarray) -> torch.Tensor:
            return torch.from_numpy(np.array(array, dtype=np.float64))

        self.base_pos = tensor(clip.root_pos)
        self.base_quat = tensor(clip.root_quat)
        self.base_lin_vel_w = tensor(clip.root_lin_vel)
        # The clip's angular velocity is in the world frame; a free joint's (the env's) in the body's.
        self.base_ang_vel = rotate_inverse(self.base_quat, tensor(clip.root_ang_vel))
        self.joint_pos = tensor(clip.joint_pos[:, joints])
        self.joint_vel = tensor(clip.joint_vel[:, joints])
        self.default_joint_pos = default_joint_pos.to(torch.float64)
        self.key_body_pos_w = tensor(clip.body_pos[:, bodies])
        self.num_frames = clip.num_frames

    def ground_height(self, xy: torch.Tensor) -> torch.Tensor:
        return torch.zeros(xy.shape[:-1], dtype=torch.float64)


def check_motion_terms(terms: list[ObsTerm], where: str) -> None:
    """A one-line `UserError` for a term of `where` that a clip frame cannot give."""
    bad = [t.name for t in terms if t.name not in MOTION_TERMS]
    if bad:
        raise UserError(
            f"{where}: {', '.join(bad)} cannot be computed from a motion clip (use {', '.join(MOTION_TERMS)})"
        )


def motion_frames(terms: list[ObsTerm], state: ClipState) -> torch.Tensor:
    """(T, width) float32: the group's terms on every frame, each `clip(value * scale)` as the env
    does (no noise: the group the discriminator reads is noise-free)."""
    functions = {**TERMS, **privileged.TERMS}
    parts = []
    for term in terms:
        value = functions[term.name](state).reshape(state.num_frames, -1)
        parts.append(torch.clamp(value * term.scale, -term.clip, term.clip))
    return torch.cat(parts, dim=-1).float()


def transitions(frames: torch.Tensor) -> torch.Tensor:
    """(T - 1, 2 * width): each frame beside the next, oldest first."""
    return torch.cat([frames[:-1], frames[1:]], dim=-1)


@dataclass
class ExpertTransitions:
    """Every clip's (s, s') rows, stacked; `names` and `counts` say which rows came from which clip."""

    rows: torch.Tensor
    names: list[str]
    counts: list[int]

    def sample(self, count: int, generator: torch.Generator | None = None) -> torch.Tensor:
        """(count, 2 * width) rows drawn uniformly, with replacement."""
        return self.rows[torch.randint(0, len(self.rows), (count,), generator=generator)]


def load_expert(
    paths: list[Path],
    terms: list[ObsTerm],
    control_dt_s: float,
    joint_names: list[str],
    default_joint_pos: torch.Tensor,
    key_bodies: list[str],
) -> ExpertTransitions:
    """The (s, s') rows of every clip at `paths`, resampled to the control rate."""
    rows, names, counts = [], [], []
    for path in paths:
        clip = resample(load_robot_clip(path)[0], 1.0 / control_dt_s)
        if clip.num_frames < 2:
            raise UserError(f"motion clip {path} is shorter than two control steps")
        state = ClipState(clip, joint_names, default_joint_pos, key_bodies, str(path))
        pairs = transitions(motion_frames(terms, state))
        rows.append(pairs)
        names.append(path.stem)
        counts.append(len(pairs))
    return ExpertTransitions(torch.cat(rows), names, counts)
