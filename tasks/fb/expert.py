"""FB-CPR's expert set: robot motion clips as rows of B's input space (an FB task's `backward` group).

Each clip is resampled to the control rate and every frame is put into a scratch copy of the env
(reference state: root pose and velocities, joint angles and velocities), so the backward rows come
from the env's own observation terms, exactly as the policy's states do. Windows of consecutive
rows never cross from one clip into the next.
"""

from __future__ import annotations

import glob
from dataclasses import dataclass
from pathlib import Path

import torch

from legged_rl.config import REPO_ROOT
from legged_rl.errors import UserError
from legged_rl.motion.data import MOTION_DIR_ENV, motion_data_dir
from tasks.tracking.tracking import RobotReference, reference_state

ENCODE_ENVS = 512
"""Parallel envs of the scratch env that encodes clip frames."""


def expand_clips(patterns: list[str], exclude: list[str] = (), setting: str = "motion clips") -> list[Path]:
    """The clip files of `patterns` (paths or globs, relative to the repository or the motion data
    folder), sorted within each pattern, minus those named in `exclude`; patterns matching nothing
    are one `UserError` naming them all, where it looked, and where the data comes from. `setting`
    names the patterns in that message (`task.expert_clips`)."""
    data = motion_data_dir()
    roots = [REPO_ROOT, *([data] if data is not None else [])]

    def matches(pattern: str) -> list[Path]:
        if Path(pattern).is_absolute():
            return sorted(Path(p) for p in glob.glob(pattern))
        for root in roots:
            found = sorted(Path(p) for p in glob.glob(str(root / pattern)))
            if found:
                return found
        return []

    found = {pattern: matches(pattern) for pattern in [*patterns, *exclude]}
    missing = [pattern for pattern in patterns if not found[pattern]]
    if missing:
        raise UserError(f"{setting} {', '.join(missing)} match no file: {_looked_in(data)}")
    # A held-out pattern that matches nothing (a typo) would silently train on the clip it meant.
    unmatched = [pattern for pattern in exclude if not found[pattern]]
    if unmatched:
        raise UserError(f"held-out clips {', '.join(unmatched)} match no file: {_looked_in(data)}")
    excluded = {p.resolve() for pattern in exclude for p in found[pattern]}
    paths: list[Path] = []
    for pattern in patterns:
        paths += [p for p in found[pattern] if p.resolve() not in excluded and p not in paths]
    return paths


def _looked_in(data: Path | None) -> str:
    """Where relative clip paths were looked for, and where the motion data comes from (one line)."""
    if data is None:
        where = f"looked in the repository {REPO_ROOT}; there is no motion data folder"
    elif not data.is_dir():
        where = f"looked in the repository {REPO_ROOT}; the motion data folder {data} does not exist"
    else:
        where = f"looked in the repository {REPO_ROOT} and the motion data folder {data}"
    # A fresh clone has no data folder: say where clips such as G1 Moves come from.
    return (
        f"{where} (clips such as G1 Moves come from the motion data folder: put it at"
        f" ../shared/data/motions beside the repository or set {MOTION_DIR_ENV} to it)"
    )


@dataclass
class ClipRows:
    """One clip's frames at the control rate, as backward rows."""

    name: str
    rows: torch.Tensor
    """(T, goal_dim) float32 backward rows."""


class StartFrames:
    """Every frame of some clips, concatenated (`RobotReference` tensors): states an episode may
    start from (`reference_state` at any frame index below `num_frames`)."""

    def __init__(self, refs: list[RobotReference]) -> None:
        for name in ("root_pos", "root_quat", "root_lin_vel", "root_ang_vel", "joint_pos", "joint_vel"):
            setattr(self, name, torch.cat([getattr(ref, name) for ref in refs]))
        self.num_frames = len(self.joint_pos)


def encode_reference(scratch, ref: RobotReference) -> torch.Tensor:
    """(T, goal_dim) float32 backward rows of every frame of `ref`, computed in `scratch` (an FB task
    env, whose own state this overwrites)."""
    n, rows = scratch.num_envs, []
    for start in range(0, ref.num_frames, n):
        frames = torch.arange(start, min(start + n, ref.num_frames))
        ids = torch.arange(len(frames))
        qpos, qvel = reference_state(scratch, scratch.default_reset_state(ids)[0], ref, frames)
        scratch.reset_to_state(ids, qpos, qvel)
        rows.append(scratch.backward_observation()[ids])
    return torch.cat(rows).float()


def encode_clips(scratch, references: list[tuple[str, RobotReference]]) -> list[ClipRows]:
    """Each named clip's backward rows (`encode_reference`)."""
    return [ClipRows(name, encode_reference(scratch, ref)) for name, ref in references]


class ExpertMotions:
    """All expert clips' backward rows, and random windows of consecutive frames within a clip."""

    def __init__(self, clips: list[ClipRows], window: int) -> None:
        usable = [c for c in clips if len(c.rows) >= window]
        if not usable:
            raise UserError(f"no expert clip has the {window} frames of one window")
        self.names = [c.name for c in usable]
        self.rows = torch.cat([c.rows for c in usable])
        lengths = torch.tensor([len(c.rows) for c in usable])
        starts = torch.cumsum(lengths, 0) - lengths
        # Every start a whole window fits after, within its clip.
        self.window = window
        self.window_starts = torch.cat(
            [
                torch.arange(s, s + n - window + 1)
                for s, n in zip(starts.tolist(), lengths.tolist(), strict=True)
            ]
        )

    @property
    def num_frames(self) -> int:
        return len(self.rows)

    def windows(self, count: int, generator: torch.Generator | None = None) -> torch.Tensor:
        """(count, window, goal_dim) windows drawn uniformly over all window starts."""
        pick = torch.randint(0, len(self.window_starts), (count,), generator=generator)
        idx = self.window_starts[pick].unsqueeze(1) + torch.arange(self.window)
        return self.rows[idx]
