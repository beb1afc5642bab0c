"""Observation terms of the env: the shared deployable and privileged ones, and the env's own truths.

Deployable terms (`legged_rl.terms.observations`) and the shared privileged ones
(`legged_rl.terms.privileged`) are written once as array code: they run here on the env's torch
tensors (the env is their state, seen through `SimTruth` for the privileged ones), in the evaluator
on numpy and in the brax adapter on JAX. The randomised physics parameters below only the training
env knows; each is a pure function of the env returning a (num_envs, size) float64 tensor.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import torch

from legged_rl.terms import privileged
from legged_rl.terms.observations import TERMS, ObservationTerm

# The shared deployable terms, by name, for callers that use one directly (reward terms, tests).
base_ang_vel = TERMS["base_ang_vel"]
projected_gravity = TERMS["projected_gravity"]
velocity_command = TERMS["velocity_command"]
joint_pos_rel = TERMS["joint_pos_rel"]
joint_vel = TERMS["joint_vel"]
last_action = TERMS["last_action"]
gait_phase = TERMS["gait_phase"]


class SimTruth:
    """An env's simulator state under the names the shared privileged terms read (anything else is
    the env's own attribute, e.g. an FB task's `hand_pos`)."""

    def __init__(self, env: Any) -> None:
        self.env = env

    def __getattr__(self, name: str) -> Any:
        return getattr(self.env, name)

    @property
    def base_lin_vel_w(self) -> torch.Tensor:
        return self.env.qvel[:, self.env.root_dof : self.env.root_dof + 3]

    @property
    def foot_forces(self) -> torch.Tensor:
        return self.env.sensordata[:, self.env.foot_contact_idx]

    @property
    def contact_threshold_n(self) -> float:
        return self.env.robot_cfg.contact_threshold_n

    @property
    def scan_points(self) -> torch.Tensor:
        return self.env.height_scan_points

    @property
    def scan_offset_m(self) -> float:
        return self.env.task_cfg.height_scan.offset_m

    def ground_height(self, xy: torch.Tensor) -> torch.Tensor:
        return self.env.terrain.height_at(xy)


def _on_truth(term: ObservationTerm) -> Callable[[Any], torch.Tensor]:
    """`term` as a function of the env."""

    def of_env(env: Any) -> torch.Tensor:
        return term(SimTruth(env))

    of_env.__name__ = term.name
    return of_env


base_lin_vel = _on_truth(privileged.TERMS["base_lin_vel"])
foot_contact = _on_truth(privileged.TERMS["foot_contact"])
base_height = _on_truth(privileged.TERMS["base_height"])
height_scan = _on_truth(privileged.TERMS["height_scan"])
base_tangent_normal = _on_truth(privileged.TERMS["base_tangent_normal"])
hand_height = _on_truth(privileged.TERMS["hand_height"])
"""For a task with hand sites (the FB task's `hand_pos`); not in `PRIVILEGED`: a task adds it."""
key_body_pos_b = _on_truth(privileged.TERMS["key_body_pos_b"])
"""For a task with key bodies (the AMP task's `key_body_pos_w`); not in `PRIVILEGED`: a task adds it."""


# ----- what only the training env knows: its randomised physics -----
def friction_scale(env: Any) -> torch.Tensor:
    return env.physics_params["friction_scale"]


def added_mass(env: Any) -> torch.Tensor:
    return env.physics_params["added_mass_kg"]


def com_offset(env: Any) -> torch.Tensor:
    return env.physics_params["com_offset_m"]


def motor_strength(env: Any) -> torch.Tensor:
    return torch.cat([env.physics_params["kp_scale"], env.physics_params["kd_scale"]], dim=-1)


DEPLOYABLE: dict[str, ObservationTerm] = TERMS
"""Terms a real robot can measure (or is commanded with); only these may appear in the `policy` group."""

PRIVILEGED: dict[str, Callable[[Any], torch.Tensor]] = {
    "base_lin_vel": base_lin_vel,
    "foot_contact": foot_contact,
    "base_height": base_height,
    "base_tangent_normal": base_tangent_normal,
    "height_scan": height_scan,
    "friction_scale": friction_scale,
    "added_mass": added_mass,
    "com_offset": com_offset,
    "motor_strength": motor_strength,
}
"""Simulator truths for the critic (and teachers) only."""

ALL_TERMS: dict[str, Callable[[Any], torch.Tensor]] = {**DEPLOYABLE, **PRIVILEGED}


def command_kind_of(name: str) -> str | None:
    """The command kind a term needs ("velocity", "motion"), or None when any task may use it."""
    term = DEPLOYABLE.get(name)
    return term.command if term is not None else None
