"""Backend factory and the torch view of a backend's state.

The env core sees only `BackendViews`: torch tensors over the backend's arrays, made without a copy
(native: `torch.from_numpy` once, the arrays are live; MJX: DLPack after every step).
"""

from __future__ import annotations

import warnings

import mujoco
import numpy as np
import torch

from legged_rl.config import BackendConfig
from legged_rl.errors import UserError

BACKENDS = ("native", "mjx")
VIEW_FIELDS = ("qpos", "qvel", "actuator_force", "sensordata")


def make_backend(cfg: BackendConfig, model: mujoco.MjModel, num_envs: int):
    if cfg.name == "native":
        from legged_rl.sim.native import NativeBackend

        return NativeBackend(model, num_envs, num_threads=cfg.num_threads)
    if cfg.name == "mjx":
        from legged_rl.sim import mjx as mjx_backend

        if cfg.x64:
            mjx_backend.enable_x64()
        return mjx_backend.MjxBackend(model, num_envs, num_devices=cfg.num_devices)
    raise UserError(f"unknown backend '{cfg.name}' (available: {', '.join(BACKENDS)})")


def to_torch(array) -> torch.Tensor:
    """A float64 torch tensor over a numpy or JAX array, zero-copy where the layout allows."""
    if isinstance(array, np.ndarray):
        if not array.flags.writeable:
            # mujoco.batch's derived fields (sensordata, actuator_force) are read-only outputs;
            # the tensor over them is read-only by convention too, so torch's warning is noise.
            with warnings.catch_warnings():
                warnings.filterwarnings("ignore", "The given NumPy array is not writable", UserWarning)
                return torch.from_numpy(array)
        return torch.from_numpy(array)
    if len(array.sharding.device_set) > 1:  # a sharded JAX array has no single buffer to share
        tensor = torch.from_numpy(np.array(array))
    else:
        tensor = torch.from_dlpack(array)  # read-only by convention: writing would mutate JAX's buffer
    return tensor if tensor.dtype == torch.float64 else tensor.double()


class BackendViews:
    """Torch tensors `qpos`, `qvel`, `actuator_force`, `sensordata` (num_envs, ...) of a backend."""

    def __init__(self, backend) -> None:
        self.backend = backend
        self.refresh(force=True)

    def refresh(self, force: bool = False) -> None:
        """Re-wrap the backend's arrays after a step or reset (a no-op for live native views)."""
        if force or not self.backend.live_views:
            for name in VIEW_FIELDS:
                setattr(self, name, to_torch(getattr(self.backend, name)))
