"""A rolling history of observation frames per env, as a policy with memory of H frames reads it."""

from __future__ import annotations

import torch


class ObservationHistory:
    """(num_envs, length, frame) buffer, oldest frame first.

    After `reset(ids)` the next `push` fills all of those envs' slots with their first frame, so a
    new episode never sees the previous one's frames (the sim2sim evaluator does the same).
    """

    def __init__(self, num_envs: int, length: int, frame_dim: int) -> None:
        if length < 1:
            raise ValueError(f"history length must be at least 1, got {length}")
        self.frames = torch.zeros(num_envs, length, frame_dim)
        self.fresh = torch.ones(num_envs, dtype=torch.bool)

    def reset(self, ids: torch.Tensor) -> None:
        self.fresh[ids] = True

    def push(self, frame: torch.Tensor) -> None:
        """Append one (num_envs, frame) observation, dropping the oldest."""
        self.frames = torch.roll(self.frames, shifts=-1, dims=1)
        self.frames[:, -1] = frame
        if self.fresh.any():
            self.frames[self.fresh] = frame[self.fresh].unsqueeze(1).expand(-1, self.frames.shape[1], -1)
            self.fresh[:] = False

    def peek(self, frame: torch.Tensor) -> torch.Tensor:
        """What `flat()` would return after `push(frame)`, leaving the history as it is."""
        frames = torch.roll(self.frames, shifts=-1, dims=1)
        frames[:, -1] = frame
        frames[self.fresh] = frame[self.fresh].unsqueeze(1).expand(-1, frames.shape[1], -1)
        return frames.reshape(frames.shape[0], -1)

    def flat(self) -> torch.Tensor:
        """(num_envs, length * frame): frames concatenated oldest to newest."""
        return self.frames.reshape(self.frames.shape[0], -1).clone()
