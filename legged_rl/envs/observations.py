"""Observation terms: pure functions of a LeggedEnv returning (num_envs, size) float64 tensors.

The deployable terms have numpy twins in `legged_rl.eval.observations` with the same names; the
sim2sim evaluator builds its observation from those and the ONNX contract alone, and a test checks
both give the same vector for the same state.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import torch

from legged_rl.envs.math import rotate_inverse, yaw_angle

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


def gait_phase(env: LeggedEnv) -> torch.Tensor:
    # The stride clock as (sin, cos): a humanoid policy times its steps by it. Deployable: the robot
    # keeps the same clock from its own control-step count.
    angle = 2.0 * torch.pi * env.gait_phase
    return torch.stack([torch.sin(angle), torch.cos(angle)], dim=-1)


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


DEPLOYABLE: dict[str, Callable[[LeggedEnv], torch.Tensor]] = {
    "base_ang_vel": base_ang_vel,
    "projected_gravity": projected_gravity,
    "velocity_command": velocity_command,
    "joint_pos_rel": joint_pos_rel,
    "joint_vel": joint_vel,
    "last_action": last_action,
    "gait_phase": gait_phase,
}
"""Terms a real robot can measure; only these may appear in the `policy` group."""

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

ALL_TERMS = {**DEPLOYABLE, **PRIVILEGED}
