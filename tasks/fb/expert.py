"""FB-CPR's expert set: robot motion clips as rows of B's input space (an FB task's `backward` group).

Each clip is resampled to the control rate and every frame is put into a scratch copy of the env
(reference state: root pose and velocities, joint angles and velocities), so the backward rows come
from the env's own observation terms, exactly as the policy's states do. Windows of consecutive
rows never cross from one clip into the next.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from legged_rl.errors import UserError
from tasks.tracking.tracking import RobotReference, reference_state

ENCODE_ENVS = 512
"""Parallel envs of the scratch env that encodes clip frames."""


@dataclass
class ClipRows:
    """One clip's frames at the control rate, as backward rows."""

    name: str
    rows: torch.Tensor
    """(T, goal_dim) float32 backward rows."""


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
