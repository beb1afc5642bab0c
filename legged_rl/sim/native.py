"""The native physics backend: N MuJoCo C simulations on mjbatch's C++ thread pool.

One `step(nstep=substeps)` call per control step keeps every physics substep inside C. All arrays
are live `(num_envs, ...)` numpy views; the env wraps them with `torch.from_numpy` (no copy).
"""

from __future__ import annotations

import os

import mujoco
import numpy as np
from mjbatch import Batch


class NativeBackend:
    """Batched MuJoCo C. Views: qpos, qvel, ctrl, actuator_force, sensordata (all float64)."""

    name = "native"

    def __init__(self, model: mujoco.MjModel, num_envs: int, num_threads: int = 0) -> None:
        threads = num_threads or os.cpu_count() or 1
        self.model = model
        self.num_envs = num_envs
        self.batch = Batch(model, num_envs, num_threads=min(threads, num_envs))
        self.qpos = self.batch.bind("qpos")
        self.qvel = self.batch.bind("qvel")
        self.ctrl = self.batch.bind("ctrl")
        self.actuator_force = self.batch.bind("actuator_force")
        self.sensordata = self.batch.bind("sensordata")
        self.state = self.batch.bind("state")

    def step(self, nstep: int) -> None:
        self.batch.step(nstep=nstep)

    def reset(self, ids: np.ndarray, keyframe: int = -1) -> None:
        """Reset the given envs to the model's qpos0 (or a keyframe); the caller then writes the state."""
        self.batch.reset(np.ascontiguousarray(ids, dtype=np.int64), keyframe=keyframe)

    def expand(self, field: str) -> np.ndarray:
        """Per-env values of an MjModel field, for domain randomisation without model copies."""
        return self.batch.expand(field)
