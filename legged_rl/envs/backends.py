"""Backend factory: the env core asks for a backend by name and sees only its numpy views."""

from __future__ import annotations

import mujoco

from legged_rl.config import BackendConfig

BACKENDS = ("native",)


def make_backend(cfg: BackendConfig, model: mujoco.MjModel, num_envs: int):
    if cfg.name == "native":
        from legged_rl.sim.native import NativeBackend

        return NativeBackend(model, num_envs, num_threads=cfg.num_threads)
    raise ValueError(f"unknown backend '{cfg.name}' (available: {', '.join(BACKENDS)})")
