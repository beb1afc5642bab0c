"""Episodes that start on a motion clip (reference-state initialisation, as DeepMimic and AMP do):
a share of resets put the robot in the pose and velocities of a random clip frame instead of the
default pose. FB-CPR's prompt command and AMP's velocity command both use it."""

from __future__ import annotations

import torch

from legged_rl.envs.legged_env import LeggedEnv
from tasks.tracking.tracking import RobotReference, reference_state


class StartFrames:
    """Every frame of some clips, concatenated (`RobotReference` tensors): states an episode may
    start from (`reference_state` at any frame index below `num_frames`)."""

    def __init__(self, refs: list[RobotReference]) -> None:
        for name in ("root_pos", "root_quat", "root_lin_vel", "root_ang_vel", "joint_pos", "joint_vel"):
            setattr(self, name, torch.cat([getattr(ref, name) for ref in refs]))
        self.num_frames = len(self.joint_pos)


def clip_start_state(
    env: LeggedEnv, ids: torch.Tensor, starts: StartFrames, share: float
) -> tuple[torch.Tensor, torch.Tensor]:
    """(qpos, qvel) for the resets `ids`: the default reset state, except that a random `share` of
    them start at a random frame of `starts`, moved onto the env's spawn point (its xy and the
    clip's height above the floor)."""
    g = env.generator
    qpos, qvel = env.default_reset_state(ids)
    pick = torch.rand(len(ids), generator=g) < share
    if pick.any():
        frames = torch.randint(0, starts.num_frames, (int(pick.sum()),), generator=g)
        root = env.root_qpos
        spawn = qpos[pick, root : root + 3].clone()  # the env's spawn point, at the default height
        clip_qpos, clip_qvel = reference_state(env, qpos[pick], starts, frames)
        clip_qpos[:, root : root + 2] = spawn[:, :2]
        clip_qpos[:, root + 2] += spawn[:, 2] - env.robot_cfg.init_base_height_m
        qpos[pick], qvel[pick] = clip_qpos, clip_qvel
    return qpos, qvel
