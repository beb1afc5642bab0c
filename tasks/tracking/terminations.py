"""Motion-tracking termination terms (BeyondMimic's tracking failures): registered functions of a
`TrackingTask`, each (num_envs,) bool; strict ">" as in BeyondMimic's code (`tasks.tracking.mdp`).

Their limits are the task's knobs (`anchor_height_limit_m`, `anchor_gravity_limit`,
`end_effector_height_limit_m`), not params: the exported contract carries them, and the evaluator
ends episodes with the same ones.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import torch

from legged_rl.terms.registry import termination_term
from tasks.tracking import mdp
from tasks.tracking.rewards import MOTION_KINDS

if TYPE_CHECKING:
    from tasks.tracking.tracking import TrackingTask


@termination_term(command=MOTION_KINDS)
def anchor_height_error(env: TrackingTask) -> torch.Tensor:
    # The anchor's height is off the reference's.
    ref = env.commands.ref_anchor_pos_w
    return mdp.anchor_height_deviates(ref, env.body_pos_w[:, 0], env.task_cfg.anchor_height_limit_m)


@termination_term(command=MOTION_KINDS)
def anchor_ori_error(env: TrackingTask) -> torch.Tensor:
    # The anchor is tilted unlike the reference's (projected gravity's z differs).
    ref = env.commands.ref_anchor_quat_w
    return mdp.anchor_ori_deviates(ref, env.body_quat_w[:, 0], env.task_cfg.anchor_gravity_limit)


@termination_term(command=MOTION_KINDS)
def end_effector_height_error(env: TrackingTask) -> torch.Tensor:
    # Any end effector's height is off the reference's (never, with no end effectors).
    ee = env.end_effector_idx
    if len(ee) == 0:
        return torch.zeros(env.num_envs, dtype=torch.bool)
    ref = env.commands.ref_body_pos_w[:, ee]
    return mdp.end_effector_height_deviates(
        ref, env.body_pos_w[:, ee], env.task_cfg.end_effector_height_limit_m
    )
