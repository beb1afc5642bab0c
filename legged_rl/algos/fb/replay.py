"""A preallocated replay buffer of transitions in CPU memory, for FB's reward-free off-policy updates.

At an episode's end the caller passes `next_obs` already replaced by the env's true final observation
(not the reset observation that follows it), so every stored (obs, action, next_obs) is a real
transition; `terminated` marks true terminations (timeouts are not terminations). With a goal space
(`goal_dim`) it also stores `next_goal`, B's input for the next state (an env's `backward` group),
likewise the true final one at an episode's end. With `rewards` it also stores the env's reward of
each transition (the auxiliary regularisers an FB agent's shaping critic learns from).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from legged_rl.atomic import atomic_output

FIELDS = ("obs", "action", "next_obs", "terminated")


class ReplayBuffer:
    """Ring buffer of `capacity` transitions: once full, new transitions overwrite the oldest.
    Optional `z_dim` > 0 also stores the rollout's z per transition, optional `goal_dim` > 0 the
    next state's goal-space row ("next_goal"), `rewards` the env's reward ("reward")."""

    def __init__(
        self,
        capacity: int,
        obs_dim: int,
        act_dim: int,
        z_dim: int = 0,
        goal_dim: int = 0,
        rewards: bool = False,
    ) -> None:
        if capacity <= 0:
            raise ValueError("replay capacity must be positive")
        self.capacity = capacity
        widths = {"obs": obs_dim, "action": act_dim, "next_obs": obs_dim, "terminated": 0}
        if z_dim:
            widths["z"] = z_dim
        if goal_dim:
            widths["next_goal"] = goal_dim
        if rewards:
            widths["reward"] = 0
        self.storage = {
            name: torch.zeros((capacity, width) if width else (capacity,), dtype=torch.float32)
            for name, width in widths.items()
        }
        self.ptr = 0
        """Where the next transition goes."""
        self.size = 0

    def __len__(self) -> int:
        return self.size

    @property
    def nbytes(self) -> int:
        """CPU memory held by the preallocated storage."""
        return sum(t.numel() * t.element_size() for t in self.storage.values())

    def add(self, obs, action, next_obs, terminated, z=None, next_goal=None, reward=None) -> None:
        """Append a batch of transitions (N, ·) (numpy arrays or tensors; terminated: (N,) bool or 0/1),
        wrapping around; of a batch longer than the capacity only the newest `capacity` are kept."""
        values = {"obs": obs, "action": action, "next_obs": next_obs, "terminated": terminated}
        for name, value in (("z", z), ("next_goal", next_goal), ("reward", reward)):
            if name in self.storage:
                if value is None:
                    raise ValueError(f"this buffer stores {name}; pass it")
                values[name] = value
        batch = {
            k: torch.as_tensor(np.asarray(v) if not torch.is_tensor(v) else v) for k, v in values.items()
        }
        n = batch["obs"].shape[0]
        if any(v.shape[0] != n for v in batch.values()):
            raise ValueError("every field of a transition batch needs the same length")
        if n > self.capacity:
            batch = {k: v[n - self.capacity :] for k, v in batch.items()}
            n = self.capacity
        idx = (self.ptr + torch.arange(n)) % self.capacity
        for name, value in batch.items():
            self.storage[name][idx] = value.to(torch.float32).reshape((n, *self.storage[name].shape[1:]))
        self.ptr = (self.ptr + n) % self.capacity
        self.size = min(self.size + n, self.capacity)

    def sample(self, batch_size: int, generator: torch.Generator | None = None) -> dict[str, torch.Tensor]:
        """A uniform sample (with replacement) of stored transitions, float32 tensors."""
        if self.size == 0:
            raise RuntimeError("cannot sample an empty replay buffer")
        idx = torch.randint(0, self.size, (batch_size,), generator=generator)
        return {name: t[idx] for name, t in self.storage.items()}

    def chronological(self) -> dict[str, torch.Tensor]:
        """Every stored transition, oldest first."""
        order = (self.ptr + torch.arange(self.size)) % self.capacity if self.size == self.capacity else None
        return {k: (t[order] if order is not None else t[: self.size]) for k, t in self.storage.items()}

    def save(self, path: str | Path, tag: int | None = None) -> int:
        """Write the filled part of the buffer (atomically) and return its size on disk in bytes.
        `tag` (e.g. the iteration it was saved at) comes back from `load`."""
        path = Path(path)
        state = {"capacity": self.capacity, "ptr": self.ptr, "size": self.size, "tag": tag}
        state["storage"] = {k: t[: self.size].clone() for k, t in self.storage.items()}
        with atomic_output(path) as tmp:
            torch.save(state, tmp)
        return path.stat().st_size

    @classmethod
    def from_file(cls, path: str | Path) -> ReplayBuffer:
        """A buffer holding exactly the transitions saved at `path`, sized to them."""
        state = _read(path)
        storage = state["storage"]
        widths = {k: (v.shape[1] if v.ndim == 2 else 0) for k, v in storage.items()}
        buffer = cls(
            max(state["size"], 1),
            widths["obs"],
            widths["action"],
            z_dim=widths.get("z", 0),
            goal_dim=widths.get("next_goal", 0),
            rewards="reward" in widths,
        )
        buffer._restore(state)
        return buffer

    def load(self, path: str | Path) -> int | None:
        """Restore a saved buffer; returns the tag it was saved with. At the same capacity the layout
        is restored exactly (so sampling with the same generator gives the same batches); otherwise
        the newest transitions are kept."""
        state = _read(path)
        self._restore(state)
        return state.get("tag")

    def _restore(self, state: dict) -> None:
        if set(state["storage"]) != set(self.storage):
            raise ValueError(f"saved buffer fields {sorted(state['storage'])} != {sorted(self.storage)}")
        if state["capacity"] == self.capacity:
            for name, saved in state["storage"].items():
                self.storage[name][: state["size"]] = saved
            self.ptr, self.size = state["ptr"], state["size"]
            return
        saved = state["storage"]
        if state["size"] == state["capacity"]:  # oldest first before re-adding
            order = (state["ptr"] + torch.arange(state["size"])) % state["capacity"]
            saved = {k: v[order] for k, v in saved.items()}
        self.ptr = self.size = 0
        self.add(
            saved["obs"],
            saved["action"],
            saved["next_obs"],
            saved["terminated"],
            saved.get("z"),
            saved.get("next_goal"),
            saved.get("reward"),
        )


def _read(path: str | Path) -> dict:
    """A saved buffer's state, read with torch's restricted unpickler (tensors and plain data)."""
    return torch.load(Path(path), weights_only=True, map_location="cpu")
