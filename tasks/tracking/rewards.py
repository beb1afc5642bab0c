"""Motion-tracking reward terms (BeyondMimic's): registered functions of a `TrackingTask`.

Each is exp(-err / sigma^2) of one tracking error (the math and its hand tests: `tasks.tracking.mdp`),
(num_envs,) float64. A sigma left out of the term's `params` takes the task's knob
(`anchor_pos_sigma_m`, ...). The regularisers the tracker weights (`action_rate`, `joint_limits`,
`termination`) are the generic ones, `legged_rl.envs.rewards`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import torch

from legged_rl.terms.registry import reward_term
from tasks.tracking import mdp

MOTION_KINDS = ("motion", "motion_window")
"""The command kinds whose term holds a reference at the current frame (`MotionCommand`'s state)."""

if TYPE_CHECKING:
    from tasks.tracking.tracking import TrackingTask


@reward_term(command=MOTION_KINDS, knobs={"sigma": "anchor_pos_sigma_m"})
def motion_anchor_pos(env: TrackingTask, *, sigma: float = 0.3) -> torch.Tensor:
    # Put the anchor body where the reference's is, in the world frame.
    return mdp.anchor_pos_error_exp(env.commands.ref_anchor_pos_w, env.body_pos_w[:, 0], sigma)


@reward_term(command=MOTION_KINDS, knobs={"sigma": "anchor_ori_sigma_rad"})
def motion_anchor_ori(env: TrackingTask, *, sigma: float = 0.4) -> torch.Tensor:
    # Turn the anchor body as the reference's is turned, in the world frame.
    return mdp.anchor_ori_error_exp(env.commands.ref_anchor_quat_w, env.body_quat_w[:, 0], sigma)


@reward_term(command=MOTION_KINDS, knobs={"sigma": "body_pos_sigma_m"})
def motion_body_pos(env: TrackingTask, *, sigma: float = 0.3) -> torch.Tensor:
    # Place every tracked body where the reference, re-anchored at the robot, has it.
    target_pos, _ = env.body_targets()
    return mdp.body_pos_error_exp(target_pos, env.body_pos_w, sigma)


@reward_term(command=MOTION_KINDS, knobs={"sigma": "body_ori_sigma_rad"})
def motion_body_ori(env: TrackingTask, *, sigma: float = 0.4) -> torch.Tensor:
    # Turn every tracked body as the re-anchored reference has it.
    _, target_quat = env.body_targets()
    return mdp.body_ori_error_exp(target_quat, env.body_quat_w, sigma)


@reward_term(command=MOTION_KINDS, knobs={"sigma": "body_lin_vel_sigma"})
def motion_body_lin_vel(env: TrackingTask, *, sigma: float = 1.0) -> torch.Tensor:
    # Move every tracked body at the reference's world-frame velocity.
    ref = env.commands.body_lin_vel[env.commands.frame]
    return mdp.body_lin_vel_error_exp(ref, env.body_lin_vel_w, sigma)


@reward_term(command=MOTION_KINDS, knobs={"sigma": "body_ang_vel_sigma"})
def motion_body_ang_vel(env: TrackingTask, *, sigma: float = 3.14) -> torch.Tensor:
    # Spin every tracked body at the reference's world-frame angular velocity.
    ref = env.commands.body_ang_vel[env.commands.frame]
    return mdp.body_ang_vel_error_exp(ref, env.body_ang_vel_w, sigma)
