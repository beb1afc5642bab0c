"""The native physics backend: N MuJoCo C simulations on `mujoco.batch`'s C++ thread pool.

One `step(nstep=substeps)` call per control step keeps every physics substep inside C. All arrays
are live `(num_envs, ...)` numpy views; the env wraps them with `torch.from_numpy` (no copy).
"""

from __future__ import annotations

import os

import mujoco
import numpy as np
from mujoco.batch import Batch

UNSTABLE_WARNINGS = [
    int(mujoco.mjtWarning.mjWARN_BADQPOS),
    int(mujoco.mjtWarning.mjWARN_BADQVEL),
    int(mujoco.mjtWarning.mjWARN_BADQACC),
]


class NativeBackend:
    """Batched MuJoCo C. Views: qpos, qvel, ctrl, actuator_force, sensordata (all float64)."""

    name = "native"
    live_views = True
    """The arrays below stay valid across steps (the env wraps them once)."""

    def __init__(self, model: mujoco.MjModel, num_envs: int, num_threads: int = 0) -> None:
        threads = num_threads or os.cpu_count() or 1
        self.model = model
        self.num_envs = num_envs
        self.batch = Batch(model, num_envs, nthread=min(threads, num_envs))
        self.qpos = self.batch.bind("qpos")
        self.qvel = self.batch.bind("qvel")
        self.ctrl = self.batch.bind("ctrl")
        self.actuator_force = self.batch.bind("actuator_force")
        self.sensordata = self.batch.bind("sensordata")
        self.state = self.batch.state
        self._warnings = self.batch.warning
        self._warning_counts = self._warnings[:, UNSTABLE_WARNINGS, 0].copy()
        self._expanded = False

    def set_ctrl(self, ctrl: np.ndarray) -> None:
        self.ctrl[:] = ctrl

    def step(self, nstep: int) -> None:
        self.batch.step(nstep=nstep)

    def reset(self, ids: np.ndarray, keyframe: int = -1) -> None:
        """Reset the given envs to the model's qpos0 (or a keyframe)."""
        self.batch.reset(np.sort(np.asarray(ids, dtype=np.int64)), keyframe=keyframe)

    def reset_to(self, ids: np.ndarray, qpos: np.ndarray, qvel: np.ndarray) -> None:
        """Reset envs `ids` and start them from the given (len(ids), nq) / (len(ids), nv) state,
        forwarded so their derived quantities (sensors) describe the new state."""
        ordered = np.sort(np.asarray(ids, dtype=np.int64))  # mujoco.batch takes sorted unique ids
        self.batch.reset(ordered, stage=mujoco.mjtStage.mjSTAGE_NONE)
        self.qpos[ids] = qpos
        self.qvel[ids] = qvel
        self.batch.forward(ordered)

    def set_qvel(self, ids: np.ndarray, qvel: np.ndarray) -> None:
        """Overwrite the velocities of envs `ids` (e.g. a push), keeping the rest of their state."""
        self.qvel[ids] = qvel

    def unstable(self) -> np.ndarray:
        """(num_envs,) bool: envs MuJoCo warned about (bad qpos/qvel/qacc) since the last call."""
        counts = self._warnings[:, UNSTABLE_WARNINGS, 0]
        flagged = (counts != self._warning_counts).any(axis=1)
        self._warning_counts = counts.copy()
        return flagged

    def expand(self, field: str) -> np.ndarray:
        """Per-env values of an MjModel field, for domain randomisation without model copies.
        Call `recompute_constants()` after writing them."""
        self._expanded = True
        return self.batch.expand(field)

    def recompute_constants(self) -> None:
        """mj_setConst per env: derived constants (e.g. whether a body's inertial frame coincides
        with its frame, which gates `body_ipos`) follow the expanded fields only after this."""
        if self._expanded:
            self.batch.set_const()
