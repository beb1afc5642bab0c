"""Domain randomisation: per-env model fields, action latency and pushes, on either backend.

Model fields are written once, when the env is built, through the backend's `expand()` (per-env
copies of MjModel fields; no model copies). The drawn values stay available as privileged
observations (friction scale, added mass, centre-of-mass shift, motor strength).
"""

from __future__ import annotations

import mujoco
import torch

from legged_rl.config import RandomizationConfig
from legged_rl.sim.model import JointMap


def _uniform(generator: torch.Generator, low: float, high: float, shape: tuple[int, ...]) -> torch.Tensor:
    u = torch.rand(shape, generator=generator, dtype=torch.float64)
    return low + (high - low) * u


class ModelRandomizer:
    """Draws and applies the per-env physics parameters; `params` holds them as (num_envs, k) tensors."""

    def __init__(self, cfg: RandomizationConfig, model: mujoco.MjModel, joints: JointMap, base_body: int):
        self.cfg, self.model, self.joints, self.base_body = cfg, model, joints, base_body

    def apply(self, backend, num_envs: int, generator: torch.Generator) -> dict[str, torch.Tensor]:
        cfg, m, n = self.cfg, self.model, num_envs
        params: dict[str, torch.Tensor] = {}
        params["friction_scale"] = _uniform(generator, *cfg.friction, (n, 1))
        if cfg.friction != [1.0, 1.0]:
            friction = backend.expand("geom_friction")
            friction[:, :, 0] = m.geom_friction[:, 0] * params["friction_scale"].numpy()
        params["added_mass_kg"] = _uniform(generator, *cfg.added_base_mass_kg, (n, 1))
        if cfg.added_base_mass_kg != [0.0, 0.0]:
            backend.expand("body_mass")[:, self.base_body] = (
                m.body_mass[self.base_body] + params["added_mass_kg"][:, 0].numpy()
            )
        w = cfg.base_com_offset_m
        params["com_offset_m"] = _uniform(generator, -w, w, (n, 3))
        if w > 0:
            backend.expand("body_ipos")[:, self.base_body] = (
                m.body_ipos[self.base_body] + params["com_offset_m"].numpy()
            )
        ids = self.joints.actuator_ids
        params["kp_scale"] = _uniform(generator, *cfg.kp_scale, (n, 1))
        params["kd_scale"] = _uniform(generator, *cfg.kd_scale, (n, 1))
        if cfg.kp_scale != [1.0, 1.0] or cfg.kd_scale != [1.0, 1.0]:
            # Position servo: force = kp*ctrl - kp*q - kd*qdot (gainprm[0] = kp, biasprm[1:3] = -kp, -kd).
            gain, bias = backend.expand("actuator_gainprm"), backend.expand("actuator_biasprm")
            kp_s, kd_s = params["kp_scale"].numpy(), params["kd_scale"].numpy()
            gain[:, ids, 0] = m.actuator_gainprm[ids, 0] * kp_s
            bias[:, ids, 1] = m.actuator_biasprm[ids, 1] * kp_s
            bias[:, ids, 2] = m.actuator_biasprm[ids, 2] * kd_s
        dofs = self.joints.dof_adr
        if cfg.joint_damping_scale != [1.0, 1.0]:
            scale = _uniform(generator, *cfg.joint_damping_scale, (n, 1)).numpy()
            backend.expand("dof_damping")[:, dofs] = m.dof_damping[dofs] * scale
        if cfg.armature_scale != [1.0, 1.0]:
            scale = _uniform(generator, *cfg.armature_scale, (n, 1)).numpy()
            backend.expand("dof_armature")[:, dofs] = m.dof_armature[dofs] * scale
        backend.recompute_constants()
        return params


class ActionDelay:
    """Per-env action latency of 0..max control steps: the motors see the action from k steps ago."""

    def __init__(self, cfg: RandomizationConfig, num_envs: int, num_actions: int, generator: torch.Generator):
        self.low, self.high = cfg.action_latency_steps
        self.generator = generator
        # A ring of the last high + 1 actions; `head` is where this step's action goes.
        self.buffer = torch.zeros(self.high + 1, num_envs, num_actions, dtype=torch.float64)
        self.head = 0
        self.delay = torch.zeros(num_envs, dtype=torch.long)
        self.envs = torch.arange(num_envs)

    def reset(self, ids: torch.Tensor) -> None:
        self.buffer[:, ids] = 0.0
        self.delay[ids] = torch.randint(self.low, self.high + 1, (len(ids),), generator=self.generator)

    def __call__(self, action: torch.Tensor) -> torch.Tensor:
        """Push this step's action; return what each env's motors act on now."""
        if self.high == 0:
            return action
        self.head = (self.head + 1) % len(self.buffer)
        self.buffer[self.head] = action
        return self.buffer[(self.head - self.delay) % len(self.buffer), self.envs]


class Pushes:
    """Random planar kicks of the base velocity every `push_interval_s` (off when 0)."""

    def __init__(
        self, cfg: RandomizationConfig, num_envs: int, control_dt_s: float, generator: torch.Generator
    ):
        self.cfg, self.generator = cfg, generator
        self.interval = int(round(cfg.push_interval_s / control_dt_s)) if cfg.push_interval_s > 0 else 0
        self.steps = torch.zeros(num_envs, dtype=torch.long)

    def reset(self, ids: torch.Tensor) -> None:
        self.steps[ids] = 0

    def due(self) -> torch.Tensor:
        """Count one step; the ids of envs to kick now."""
        if self.interval == 0:
            return torch.zeros(0, dtype=torch.long)
        self.steps += 1
        return (self.steps % self.interval == 0).nonzero().squeeze(-1)

    def kick(self, n: int) -> torch.Tensor:
        v = self.cfg.push_vel_xy_mps
        return _uniform(self.generator, -v, v, (n, 2))
