"""Generic termination terms: what ends an episode early, chosen in `task.terminations`.

Each is a registered term (`legged_rl.terms.registry`) returning (num_envs,) bool; the env ends the
episodes where any chosen term fires (an exploded sim ends them too, on its own). Time-outs are not
terminations: they end episodes separately and PPO bootstraps from them.

Thresholds that the exported contract carries to the evaluator (`robot.min_base_height_m`,
`robot.max_tilt_rad`) stay in the robot config rather than in a term's params, so the evaluator
ends episodes where training did.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import torch

from legged_rl.terms.registry import termination_term

if TYPE_CHECKING:
    from legged_rl.envs.legged_env import LeggedEnv


@termination_term
def fall(env: LeggedEnv) -> torch.Tensor:
    # A fall: base too low above the ground or tilted too far (both at once catch a robot sinking
    # while upright).
    height = env.base_height_above_ground
    tilt = torch.acos(torch.clamp(-env.projected_gravity[:, 2], -1.0, 1.0))
    return (height < env.robot_cfg.min_base_height_m) | (tilt > env.robot_cfg.max_tilt_rad)


@termination_term
def stepped_into_gap(env: LeggedEnv, *, below_m: float = -0.07) -> torch.Tensor:
    # A foot in a pit of the sparse terrains (stepping stones, beams, gaps: their solid tops are at
    # 0 ± a few cm, their pits 1 m down). `fall` misses it: over a pit the ground under the base is
    # the pit's floor. The default matches the track walk's step-off (legged_rl/eval/track.py:
    # STEP_OFF_DEPTH_M below the lowest stone top); only for terrains whose tops are at 0.
    return (env.foot_pos[..., 2] < below_m).any(dim=-1)
