"""Velocity-locomotion reward terms: pure functions of the env, each (num_envs,) float64.

Weights live in the task config; signs there say reward or penalty (legged_gym convention).
"""

from __future__ import annotations

import torch

from legged_rl.envs import observations as obs
from legged_rl.envs.legged_env import LeggedEnv


def track_lin_vel_xy(env: LeggedEnv) -> torch.Tensor:
    # Follow the commanded planar velocity in the base frame; exp kernel keeps the gradient bounded.
    err = (env.commands.command[:, :2] - obs.base_lin_vel(env)[:, :2]).square().sum(-1)
    return torch.exp(-err / env.task_cfg.tracking_sigma)


def track_ang_vel_z(env: LeggedEnv) -> torch.Tensor:
    # Follow the commanded yaw rate.
    err = (env.commands.command[:, 2] - obs.base_ang_vel(env)[:, 2]).square()
    return torch.exp(-err / env.task_cfg.tracking_sigma)


def lin_vel_z(env: LeggedEnv) -> torch.Tensor:
    # Do not bounce.
    return obs.base_lin_vel(env)[:, 2].square()


def ang_vel_xy(env: LeggedEnv) -> torch.Tensor:
    # Do not roll or pitch quickly.
    return obs.base_ang_vel(env)[:, :2].square().sum(-1)


def flat_orientation(env: LeggedEnv) -> torch.Tensor:
    # Keep the base level.
    return env.projected_gravity[:, :2].square().sum(-1)


def torques(env: LeggedEnv) -> torch.Tensor:
    # Spend little effort.
    return env.joint_torque.square().sum(-1)


def joint_acc(env: LeggedEnv) -> torch.Tensor:
    # Move joints smoothly.
    return ((env.joint_vel - env.prev_joint_vel) / env.control_dt_s).square().sum(-1)


def action_rate(env: LeggedEnv) -> torch.Tensor:
    # Do not chatter between control steps.
    return (env.action - env.last_action).square().sum(-1)


def feet_air_time(env: LeggedEnv) -> torch.Tensor:
    # Take real steps: reward each touchdown by how long the foot was in the air beyond a target,
    # only while a motion is commanded (legged_gym's term).
    contact = env.foot_contact
    first_contact = (env.feet_air_time > 0) & contact
    env.feet_air_time += env.control_dt_s
    reward = ((env.feet_air_time - env.task_cfg.feet_air_time_target_s) * first_contact).sum(-1)
    env.feet_air_time *= ~contact
    moving = env.commands.command[:, :2].norm(dim=-1) > 0.1
    return reward * moving


def termination(env: LeggedEnv) -> torch.Tensor:
    # Falling ends the episode early; timeouts are not penalised.
    return env._fell.double()
