"""Observation terms of the env: the shared deployable ones and the env's privileged truths.

Deployable terms are written once in `legged_rl.terms.observations` and run here on the env's
torch tensors (the env is their state) and in the evaluator on numpy. The privileged terms below
are simulator truths for the critic and for teachers only; each is a pure function of a LeggedEnv
returning a (num_envs, size) float64 tensor.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import torch

from legged_rl.envs.math import rotate_inverse, yaw_angle
from legged_rl.terms.observations import TERMS, ObservationTerm

if TYPE_CHECKING:
    from legged_rl.envs.legged_env import LeggedEnv

# The shared deployable terms, by name, for callers that use one directly (reward terms, tests).
base_ang_vel = TERMS["base_ang_vel"]
projected_gravity = TERMS["projected_gravity"]
velocity_command = TERMS["velocity_command"]
joint_pos_rel = TERMS["joint_pos_rel"]
joint_vel = TERMS["joint_vel"]
last_action = TERMS["last_action"]
gait_phase = TERMS["gait_phase"]


def base_lin_vel(env: LeggedEnv) -> torch.Tensor:
    return rotate_inverse(env.base_quat, env.qvel[:, env.root_dof : env.root_dof + 3])


def foot_contact(env: LeggedEnv) -> torch.Tensor:
    return env.foot_contact.double()


def base_height(env: LeggedEnv) -> torch.Tensor:
    return env.base_height_above_ground.unsqueeze(-1)


def height_scan(env: LeggedEnv) -> torch.Tensor:
    # Base height above the terrain at grid points around the base (yaw-aligned), minus an offset:
    # what a scanner under the robot would give; the terrain's height field answers it exactly.
    points = env.height_scan_points  # (P, 2) in the base yaw frame
    yaw = yaw_angle(env.base_quat)
    cos, sin = torch.cos(yaw)[:, None], torch.sin(yaw)[:, None]
    x = env.base_pos[:, :1] + cos * points[:, 0] - sin * points[:, 1]
    y = env.base_pos[:, 1:2] + sin * points[:, 0] + cos * points[:, 1]
    ground = env.terrain.height_at(torch.stack([x, y], dim=-1))
    return env.base_pos[:, 2:3] - ground - env.task_cfg.height_scan.offset_m


def friction_scale(env: LeggedEnv) -> torch.Tensor:
    return env.physics_params["friction_scale"]


def added_mass(env: LeggedEnv) -> torch.Tensor:
    return env.physics_params["added_mass_kg"]


def com_offset(env: LeggedEnv) -> torch.Tensor:
    return env.physics_params["com_offset_m"]


def motor_strength(env: LeggedEnv) -> torch.Tensor:
    return torch.cat([env.physics_params["kp_scale"], env.physics_params["kd_scale"]], dim=-1)


DEPLOYABLE: dict[str, ObservationTerm] = TERMS
"""Terms a real robot can measure (or is commanded with); only these may appear in the `policy` group."""

PRIVILEGED: dict[str, Callable[[LeggedEnv], torch.Tensor]] = {
    "base_lin_vel": base_lin_vel,
    "foot_contact": foot_contact,
    "base_height": base_height,
    "height_scan": height_scan,
    "friction_scale": friction_scale,
    "added_mass": added_mass,
    "com_offset": com_offset,
    "motor_strength": motor_strength,
}
"""Simulator truths for the critic (and teachers) only."""

ALL_TERMS: dict[str, Callable[[LeggedEnv], torch.Tensor]] = {**DEPLOYABLE, **PRIVILEGED}


def command_kind_of(name: str) -> str | None:
    """The command kind a term needs ("velocity", "motion"), or None when any task may use it."""
    term = DEPLOYABLE.get(name)
    return term.command if term is not None else None
