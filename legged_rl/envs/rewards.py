"""Generic reward terms: regularisers any task may weight (none reads a command).

Each is a registered term (`legged_rl.terms.registry`): a pure function of the env returning
(num_envs,) float64, unweighted; the task config gives its weight (a sign there says reward or
penalty, the legged_gym convention) and its parameters. Family terms live with their family
(`tasks/locomotion/rewards.py`, `tasks/tracking/rewards.py`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import torch

from legged_rl.envs import observations as obs
from legged_rl.terms.registry import reward_term

if TYPE_CHECKING:
    from legged_rl.envs.legged_env import LeggedEnv


@reward_term
def lin_vel_z(env: LeggedEnv) -> torch.Tensor:
    # Do not bounce.
    return obs.base_lin_vel(env)[:, 2].square()


@reward_term
def ang_vel_xy(env: LeggedEnv) -> torch.Tensor:
    # Do not roll or pitch quickly.
    return obs.base_ang_vel(env)[:, :2].square().sum(-1)


@reward_term
def flat_orientation(env: LeggedEnv) -> torch.Tensor:
    # Keep the base level.
    return env.projected_gravity[:, :2].square().sum(-1)


@reward_term
def torques(env: LeggedEnv) -> torch.Tensor:
    # Spend little effort.
    return env.joint_torque.square().sum(-1)


@reward_term
def joint_acc(env: LeggedEnv) -> torch.Tensor:
    # Move joints smoothly.
    return ((env.joint_vel - env.prev_joint_vel) / env.control_dt_s).square().sum(-1)


@reward_term
def action_rate(env: LeggedEnv) -> torch.Tensor:
    # Do not chatter between control steps: sum_j (a_j - a_prev_j)^2.
    return (env.action - env.last_action).square().sum(-1)


@reward_term
def feet_slip(env: LeggedEnv) -> torch.Tensor:
    # A foot on the ground should not slide.
    planar_speed_sq = env.foot_vel[..., :2].square().sum(-1)
    return (planar_speed_sq * env.foot_contact).sum(-1)


@reward_term
def undesired_contacts(env: LeggedEnv) -> torch.Tensor:
    # Thighs, shanks and torso should not touch anything.
    return env.undesired_contacts.double().sum(-1)


@reward_term
def self_collision(env: LeggedEnv) -> torch.Tensor:
    # Do not hit yourself (only counts where the model lets robot parts collide with each other).
    return env.self_contacts


@reward_term
def alive(env: LeggedEnv) -> torch.Tensor:
    # A small bonus per step not fallen.
    return (~env.fell).double()


@reward_term
def termination(env: LeggedEnv) -> torch.Tensor:
    # Falling (any termination term but an explosion) ends the episode early; timeouts are not
    # penalised.
    return env.fell.double()


def soft_joint_limits(
    lower: torch.Tensor, upper: torch.Tensor, factor: float = 0.9
) -> tuple[torch.Tensor, torch.Tensor]:
    """Joint limits (J,) shrunk about their midpoint to `factor` of their span (Isaac Lab's
    soft_joint_pos_limit_factor; BeyondMimic's G1 uses 0.9)."""
    mid, half = (lower + upper) / 2, (upper - lower) / 2
    return mid - factor * half, mid + factor * half


def joint_limit_penalty(
    joint_pos: torch.Tensor, soft_lower: torch.Tensor, soft_upper: torch.Tensor
) -> torch.Tensor:
    """Radians beyond the soft limits, summed over joints, (N, J) -> (N,); limits (J,) or (N, J)."""
    below = (soft_lower - joint_pos).clamp(min=0.0)
    above = (joint_pos - soft_upper).clamp(min=0.0)
    return (below + above).sum(-1)


@reward_term(name="joint_limits", knobs={"soft_limit": "soft_joint_limit"})
class JointLimits:
    """Stay inside the soft joint range: `soft_limit` of each joint's hard range, centred on it
    (default: `task.soft_joint_limit`). The soft limits are computed once, when the env is built."""

    def __init__(self, env: LeggedEnv, *, soft_limit: float = 0.9) -> None:
        self.lower, self.upper = soft_joint_limits(env.joint_range[:, 0], env.joint_range[:, 1], soft_limit)

    def __call__(self, env: LeggedEnv) -> torch.Tensor:
        # Penalise each radian beyond the soft limits.
        return joint_limit_penalty(env.joint_pos, self.lower, self.upper)
