"""Velocity-locomotion reward terms: registered functions of the env, each (num_envs,) float64.

Weights and parameters live in the task config (`task.rewards`); a parameter left out there takes
the family's knob where the term names one (`tracking_sigma`, `feet_air_time_target_s`, ...), else
its default here. The generic regularisers are `legged_rl.envs.rewards`.
"""

from __future__ import annotations

import torch

from legged_rl.envs import observations as obs
from legged_rl.envs.legged_env import LeggedEnv
from legged_rl.errors import UserError
from legged_rl.terms.registry import reward_term


@reward_term(command="velocity", knobs={"sigma": "tracking_sigma"})
def track_lin_vel_xy(env: LeggedEnv, *, sigma: float = 0.25) -> torch.Tensor:
    # Follow the commanded planar velocity in the base frame; exp kernel keeps the gradient bounded.
    err = (env.commands.command[:, :2] - obs.base_lin_vel(env)[:, :2]).square().sum(-1)
    return torch.exp(-err / sigma)


@reward_term(command="velocity", knobs={"sigma": "tracking_sigma"})
def track_lin_vel_progress(env: LeggedEnv, *, sigma: float = 0.25, min_speed: float = 0.1) -> torch.Tensor:
    # Progress along the commanded planar direction as a fraction of the commanded speed, capped at 1
    # (Extreme Parkour's goal-velocity term, Cheng et al. 2023): standing earns 0 and backing off
    # below 0, where the exp kernel above still pays exp(-|c|^2 / sigma) for standing (0.3 of its
    # best at 0.55 m/s), a safe optimum for a policy that sees a gap ahead. Under a command slower
    # than `min_speed` it pays the kernel for staying put.
    command = env.commands.command[:, :2]
    velocity = obs.base_lin_vel(env)[:, :2]
    speed = command.norm(dim=-1)
    moving = speed >= min_speed
    progress = (velocity * command).sum(-1) / speed.clamp_min(min_speed).square()
    still = torch.exp(-velocity.square().sum(-1) / sigma)
    return torch.where(moving, progress.clamp(-1.0, 1.0), still)


@reward_term(command="velocity", knobs={"sigma": "tracking_sigma"})
def track_ang_vel_z(env: LeggedEnv, *, sigma: float = 0.25) -> torch.Tensor:
    # Follow the commanded yaw rate.
    err = (env.commands.command[:, 2] - obs.base_ang_vel(env)[:, 2]).square()
    return torch.exp(-err / sigma)


@reward_term(name="feet_air_time", command="velocity", knobs={"target_s": "feet_air_time_target_s"})
class FeetAirTime:
    """Take real steps: reward each touchdown by how long the foot was in the air beyond
    `target_s`, only while a motion is commanded (legged_gym's term). Owns each foot's air time."""

    def __init__(self, env: LeggedEnv, *, target_s: float = 0.2) -> None:
        self.target_s = target_s
        self.air_time = torch.zeros(env.num_envs, len(env.robot_cfg.foot_sites), dtype=torch.float64)
        """(num_envs, feet) seconds since each foot last touched down."""

    def __call__(self, env: LeggedEnv) -> torch.Tensor:
        # Pay out at first contact; the clock runs in the air and stops on the ground.
        contact = env.foot_contact
        first_contact = (self.air_time > 0) & contact
        self.air_time += env.control_dt_s
        reward = ((self.air_time - self.target_s) * first_contact).sum(-1)
        self.air_time *= ~contact
        moving = env.commands.command[:, :2].norm(dim=-1) > 0.1
        return reward * moving

    def reset(self, ids: torch.Tensor) -> None:
        self.air_time[ids] = 0.0


@reward_term(knobs={"target_m": "base_height_target_m"})
def base_height(env: LeggedEnv, *, target_m: float = 0.0) -> torch.Tensor:
    # Hold the base at its nominal height above the ground under it.
    return (env.base_height_above_ground - target_m).square()


@reward_term(knobs={"target_m": "foot_clearance_target_m"})
def feet_clearance(env: LeggedEnv, *, target_m: float = 0.08) -> torch.Tensor:
    # Swing feet at the target height above the terrain (squared error, feet in the air only).
    err = (env.foot_height - target_m).square()
    return (err * ~env.foot_contact).sum(-1)


@reward_term(command="velocity")
def gait_contact(env: LeggedEnv) -> torch.Tensor:
    # Biped contact schedule from the stride clock: the first foot stands during the first half of
    # the period, the second during the other half; reward each foot matching it. Standing
    # commands ask for both feet down.
    stance_first = env.gait_phase < 0.5
    want = torch.stack([stance_first, ~stance_first], dim=-1)
    standing = env.commands.command.norm(dim=-1) < 0.1
    want = want | standing[:, None]
    return (env.foot_contact[:, :2] == want).double().sum(-1)


@reward_term(command="velocity")
def stand_still(env: LeggedEnv) -> torch.Tensor:
    # Under a zero command, hold the default pose.
    standing = env.commands.command.norm(dim=-1) < 0.1
    return (env.joint_pos - env.default_joint_pos).abs().sum(-1) * standing


@reward_term(name="joint_deviation", knobs={"joints": "deviation_joints"})
class JointDeviation:
    """Posture: keep `joints` (all policy joints if empty; default `task.deviation_joints`) near
    the default pose, e.g. a humanoid's hip roll and yaw, which walking does not need."""

    def __init__(self, env: LeggedEnv, *, joints: list[str] | None = None) -> None:
        names = env.robot_cfg.joint_names
        unknown = sorted(set(joints or []) - set(names))
        if unknown:
            raise UserError(f"joint_deviation: joints {unknown} are not policy joints")
        self.idx = torch.as_tensor([names.index(j) for j in (joints or names)])

    def __call__(self, env: LeggedEnv) -> torch.Tensor:
        # Squared distance of the chosen joints from the default pose.
        return (env.joint_pos[:, self.idx] - env.default_joint_pos[self.idx]).square().sum(-1)
