"""The latest policy transitions (s, s'), which the discriminator is trained against."""

from __future__ import annotations

import torch


class TransitionReplay:
    """A ring of the last `capacity` rows (float32)."""

    def __init__(self, capacity: int, width: int) -> None:
        if capacity < 1:
            raise ValueError(f"replay capacity must be >= 1, not {capacity}")
        self.rows = torch.zeros(capacity, width)
        self.next = 0
        self.size = 0

    def add(self, rows: torch.Tensor) -> None:
        n = len(rows)
        capacity = len(self.rows)
        if n >= capacity:  # only the newest fit
            self.rows.copy_(rows[-capacity:])
            self.next, self.size = 0, capacity
            return
        end = self.next + n
        if end <= capacity:
            self.rows[self.next : end] = rows
        else:  # wrap around
            split = capacity - self.next
            self.rows[self.next :] = rows[:split]
            self.rows[: n - split] = rows[split:]
        self.next = end % capacity
        self.size = min(self.size + n, capacity)

    def sample(self, count: int, generator: torch.Generator | None = None) -> torch.Tensor:
        if self.size == 0:
            raise RuntimeError("the replay is empty: collect transitions before sampling")
        return self.rows[torch.randint(0, self.size, (count,), generator=generator)]
