"""Observation terms: pure functions of a LeggedEnv returning (num_envs, size) float64 tensors.

The deployable terms have numpy twins in `legged_rl.eval.observations` with the same names; the
sim2sim evaluator builds its observation from those and the ONNX contract alone, and a test checks
both give the same vector for the same state.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import torch

from legged_rl.envs.math import rotate_inverse

if TYPE_CHECKING:
    from legged_rl.envs.legged_env import LeggedEnv


def base_ang_vel(env: LeggedEnv) -> torch.Tensor:
    # A free joint's angular velocity is already in the body frame: what a base-mounted gyro reads.
    return env.qvel[:, env.root_dof + 3 : env.root_dof + 6]


def base_lin_vel(env: LeggedEnv) -> torch.Tensor:
    return rotate_inverse(env.base_quat, env.qvel[:, env.root_dof : env.root_dof + 3])


def projected_gravity(env: LeggedEnv) -> torch.Tensor:
    return env.projected_gravity


def velocity_command(env: LeggedEnv) -> torch.Tensor:
    return env.commands.command


def joint_pos_rel(env: LeggedEnv) -> torch.Tensor:
    return env.joint_pos - env.default_joint_pos


def joint_vel(env: LeggedEnv) -> torch.Tensor:
    return env.joint_vel


def last_action(env: LeggedEnv) -> torch.Tensor:
    return env.last_action


def foot_contact(env: LeggedEnv) -> torch.Tensor:
    return env.foot_contact.double()


def base_height(env: LeggedEnv) -> torch.Tensor:
    return env.qpos[:, env.root_qpos + 2 : env.root_qpos + 3]


DEPLOYABLE: dict[str, Callable[[LeggedEnv], torch.Tensor]] = {
    "base_ang_vel": base_ang_vel,
    "projected_gravity": projected_gravity,
    "velocity_command": velocity_command,
    "joint_pos_rel": joint_pos_rel,
    "joint_vel": joint_vel,
    "last_action": last_action,
}
"""Terms a real robot can measure; only these may appear in the `policy` group."""

PRIVILEGED: dict[str, Callable[[LeggedEnv], torch.Tensor]] = {
    "base_lin_vel": base_lin_vel,
    "foot_contact": foot_contact,
    "base_height": base_height,
}
"""Simulator truths for the critic (and teachers) only."""

ALL_TERMS = {**DEPLOYABLE, **PRIVILEGED}
