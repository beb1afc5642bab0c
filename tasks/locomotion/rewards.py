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


def base_height(env: LeggedEnv) -> torch.Tensor:
    # Hold the base at its nominal height above the ground under it.
    return (env.base_height_above_ground - env.task_cfg.base_height_target_m).square()


def feet_slip(env: LeggedEnv) -> torch.Tensor:
    # A foot on the ground should not slide.
    planar_speed_sq = env.foot_vel[..., :2].square().sum(-1)
    return (planar_speed_sq * env.foot_contact).sum(-1)


def feet_clearance(env: LeggedEnv) -> torch.Tensor:
    # Swing feet at the target height above the terrain (squared error, feet in the air only).
    err = (env.foot_height - env.task_cfg.foot_clearance_target_m).square()
    return (err * ~env.foot_contact).sum(-1)


def alive(env: LeggedEnv) -> torch.Tensor:
    # A small bonus per step not fallen.
    return (~env.fell).double()


def undesired_contacts(env: LeggedEnv) -> torch.Tensor:
    # Thighs, shanks and torso should not touch anything.
    return env.undesired_contacts.double().sum(-1)


def self_collision(env: LeggedEnv) -> torch.Tensor:
    # Do not hit yourself (only counts where the model lets robot parts collide with each other).
    return env.self_contacts


def joint_limits(env: LeggedEnv) -> torch.Tensor:
    # Stay inside the soft joint range (a fraction of the hard range, centred on it).
    low, high = env.joint_range[:, 0], env.joint_range[:, 1]
    mid, half = (low + high) / 2, (high - low) / 2 * env.task_cfg.soft_joint_limit
    q = env.joint_pos
    return ((mid - half - q).clamp(min=0.0) + (q - mid - half).clamp(min=0.0)).sum(-1)


def gait_contact(env: LeggedEnv) -> torch.Tensor:
    # Biped contact schedule from the stride clock: the first foot stands during the first half of
    # the period, the second during the other half; reward each foot matching it. Standing
    # commands ask for both feet down.
    stance_first = env.gait_phase < 0.5
    want = torch.stack([stance_first, ~stance_first], dim=-1)
    standing = env.commands.command.norm(dim=-1) < 0.1
    want = want | standing[:, None]
    return (env.foot_contact[:, :2] == want).double().sum(-1)


def stand_still(env: LeggedEnv) -> torch.Tensor:
    # Under a zero command, hold the default pose.
    standing = env.commands.command.norm(dim=-1) < 0.1
    return (env.joint_pos - env.default_joint_pos).abs().sum(-1) * standing


def joint_deviation(env: LeggedEnv) -> torch.Tensor:
    # Posture: keep the task's `deviation_joints` (all joints if empty) near the default pose,
    # e.g. a humanoid's hip roll and yaw, which walking does not need.
    idx = env.deviation_joint_idx
    return (env.joint_pos[:, idx] - env.default_joint_pos[idx]).square().sum(-1)


def termination(env: LeggedEnv) -> torch.Tensor:
    # Falling ends the episode early; timeouts are not penalised.
    return env.fell.double()


REGULARISERS = (
    "lin_vel_z",
    "ang_vel_xy",
    "flat_orientation",
    "torques",
    "joint_acc",
    "action_rate",
    "feet_slip",
    "undesired_contacts",
    "self_collision",
    "joint_limits",
    "alive",
    "termination",
)
"""The terms above that read no command: what a task without one (FB's) may weight."""
