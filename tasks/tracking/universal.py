"""The universal tracker: one G1 policy for any clip, commanded by a window of the reference.

The command term (`MotionLibraryCommand`) holds a library of clips (`task.motion.clips`, paths or
globs, minus the held-out `task.motion.validation_clips`) laid end to end on the control-rate grid.
Each env plays one clip from a start drawn across clips and phases by failure
(`LibraryStartSampler`), begins on the reference's state there, and times out at its clip's end.
The policy reads the next K frames of its clip (`task.motion.window_offsets`) through the shared
window terms (`legged_rl.terms.observations.motion_window`), which the evaluator computes the same
way from any clip file; the rewards and terminations are the single-clip tracker's, on the current
frame. The exported contract's kind is `motion_window` (`legged_rl/contract/motion_window.py`).
"""

from __future__ import annotations

import glob
from pathlib import Path

import numpy as np
import torch

from legged_rl.config import MotionConfig
from legged_rl.contract.motion import REFERENCE_FIELDS
from legged_rl.contract.motion_window import KIND, validate_offsets, window_block
from legged_rl.contract.rules import ContractError
from legged_rl.errors import UserError
from legged_rl.motion.clip import MotionClip
from legged_rl.motion.data import expand_clips
from legged_rl.motion.lookup import resample
from tasks.tracking.sampling import LibraryStartSampler
from tasks.tracking.tracking import MotionCommand, TrackingTask, load_reference

TENSOR_FIELDS = ("root_pos", "root_quat", "root_lin_vel", "root_ang_vel", "joint_pos", "joint_vel")
BODY_FIELDS = ("body_pos", "body_quat", "body_lin_vel", "body_ang_vel")


def training_clips(cfg: MotionConfig) -> list[Path]:
    """The clips `cfg.clips` matches minus `cfg.validation_clips`. A clip named outright in both
    lists is refused in one line: a validation clip is never trained on."""
    if not cfg.clips:
        raise UserError("task.motion.clips is empty: a universal tracker needs the clips it trains on")
    held = (
        expand_clips(list(cfg.validation_clips), setting="task.motion.validation_clips")
        if cfg.validation_clips
        else []
    )
    held_set = {p.resolve() for p in held}
    named = [p for p in cfg.clips if not glob.has_magic(p)]
    both = (
        sorted(str(p) for p in expand_clips(named, setting="task.motion.clips") if p.resolve() in held_set)
        if named
        else []
    )
    if both:
        raise UserError(
            f"task.motion.clips and task.motion.validation_clips both name {', '.join(both)}:"
            " a validation clip is never trained on"
        )
    train = [
        p for p in expand_clips(list(cfg.clips), setting="task.motion.clips") if p.resolve() not in held_set
    ]
    if not train:
        raise UserError("task.motion.clips match only validation clips: nothing is left to train on")
    return train


def clip_arrays(
    clip: MotionClip, joint_names: list[str], bodies: list[str], source: str
) -> dict[str, np.ndarray]:
    """A control-rate clip's arrays (T, ...) float64: root and joints (the policy's joint order) and
    the tracked bodies (anchor first); a clip without them is refused in one line."""
    missing = sorted(set(joint_names) - set(clip.joint_names))
    absent = sorted(set(bodies) - set(clip.body_names))
    if missing or absent:
        raise UserError(f"motion clip {source} lacks the policy joints {missing} or tracked bodies {absent}")
    if clip.num_frames < 2:
        raise UserError(f"motion clip {source} is shorter than two control steps")
    joints = [clip.joint_names.index(j) for j in joint_names]
    body_idx = [clip.body_names.index(b) for b in bodies]
    arrays = {name: getattr(clip, name) for name in TENSOR_FIELDS}
    arrays["joint_pos"], arrays["joint_vel"] = clip.joint_pos[:, joints], clip.joint_vel[:, joints]
    arrays.update({name: getattr(clip, name)[:, body_idx] for name in BODY_FIELDS})
    return {k: np.array(v, dtype=np.float64) for k, v in arrays.items()}


class MotionLibraryCommand(MotionCommand):
    """The reference of every env's own clip, all clips laid end to end on one frame axis.

    `frame` (N,) is a frame of that axis, so the single-clip tracker's attributes (ref_joint_pos,
    ref_body_pos_w, body_lin_vel[frame], ...) and its rewards and terminations read it unchanged;
    `clip_end` (N,) is the last frame of each env's clip. The window terms read window_joint_pos
    (N, K, J), window_anchor_pos_w (N, K, 3), window_anchor_quat_w and window_root_quat_w (N, K, 4),
    window_root_lin_vel_w and window_root_ang_vel_w (N, K, 3): frames min(frame + offset, clip_end)."""

    kind = KIND

    def __init__(self, env: TrackingTask, cfg: MotionConfig) -> None:
        self.env, self.cfg = env, cfg
        self.num_envs = env.num_envs
        try:
            validate_offsets(list(cfg.window_offsets), "task.motion.window_offsets")
        except ContractError as err:
            raise UserError(str(err)) from None
        self.offsets = torch.as_tensor(list(cfg.window_offsets), dtype=torch.long)
        fps, joints, bodies = 1.0 / env.control_dt_s, env.robot_cfg.joint_names, env.tracked_bodies
        self.clip_paths = training_clips(cfg)
        library = [
            clip_arrays(resample(load_reference(str(p)), fps), joints, bodies, str(p))
            for p in self.clip_paths
        ]
        frames = torch.tensor([len(a["root_pos"]) for a in library])
        self.clip_frames = frames
        """(C,) frames of each clip."""
        self.clip_start = torch.cumsum(frames, 0) - frames
        """(C,) each clip's first frame on the library's frame axis."""
        for name in (*TENSOR_FIELDS, *BODY_FIELDS):
            setattr(self, name, torch.from_numpy(np.concatenate([a[name] for a in library])))
        self.num_frames = int(frames.sum())
        # The default clip the exported policy carries (what `legged-rl eval POLICY` plays).
        self.clip = resample(load_reference(cfg.clip), fps)
        self.default_reference = clip_arrays(self.clip, joints, bodies, cfg.clip)
        self.frame = torch.zeros(self.num_envs, dtype=torch.long)
        self.clip_id = torch.zeros(self.num_envs, dtype=torch.long)
        self.clip_end = torch.full((self.num_envs,), int(frames[0]) - 1, dtype=torch.long)
        self.start_bin = torch.zeros(self.num_envs, dtype=torch.long)
        self.started = torch.zeros(self.num_envs, dtype=torch.bool)
        spans = ((frames - 1).double() * env.control_dt_s).tolist()
        self.sampler = LibraryStartSampler(
            spans,
            cfg.bin_s,
            alpha=cfg.sampler_alpha,
            uniform_share=cfg.sampler_uniform_share,
            kernel_lambda=cfg.sampler_kernel_lambda,
            kernel_size=cfg.sampler_kernel_size,
            generator=env.generator,
            mode=cfg.start,
        )

    # ----- the window (what the shared window terms read) -----
    @property
    def window_frames(self) -> torch.Tensor:
        """(N, K) the window's frames on the library axis, each env's clip's last held past its end."""
        return torch.minimum(self.frame[:, None] + self.offsets, self.clip_end[:, None])

    @property
    def window_joint_pos(self) -> torch.Tensor:
        return self.joint_pos[self.window_frames]

    @property
    def window_anchor_pos_w(self) -> torch.Tensor:
        return self.body_pos[self.window_frames, 0]

    @property
    def window_anchor_quat_w(self) -> torch.Tensor:
        return self.body_quat[self.window_frames, 0]

    @property
    def window_root_quat_w(self) -> torch.Tensor:
        return self.root_quat[self.window_frames]

    @property
    def window_root_lin_vel_w(self) -> torch.Tensor:
        return self.root_lin_vel[self.window_frames]

    @property
    def window_root_ang_vel_w(self) -> torch.Tensor:
        return self.root_ang_vel[self.window_frames]

    # ----- CommandTerm -----
    def step(self) -> None:
        self.frame = torch.minimum(self.frame + 1, self.clip_end)

    def finished(self) -> torch.Tensor:
        return self.frame >= self.clip_end

    def reset_state(self, ids: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Reference-state initialisation at a start drawn across clips and phases by failure."""
        ended = ids[self.started[ids]]
        if len(ended) > 0:  # the episodes that ended here tell the sampler where the policy fails
            self.sampler.update(self.start_bin[ended], self.env.terminations[ended])
        clips, times, bins = self.sampler.sample_starts(len(ids))
        local = torch.round(times / self.env.control_dt_s).long()
        local = torch.minimum(local.clamp(min=0), self.clip_frames[clips] - 2)
        self.frame[ids] = self.clip_start[clips] + local
        self.clip_id[ids] = clips
        self.clip_end[ids] = self.clip_start[clips] + self.clip_frames[clips] - 1
        self.start_bin[ids] = bins
        return self.noisy_reference_state(ids, self.frame[ids])

    def embedded_reference(self) -> dict:
        """The default clip's arrays: what `legged-rl eval POLICY` plays without `--motion`."""
        return {name: self.default_reference[name] for name in REFERENCE_FIELDS}

    def contract(self) -> dict:
        """The single-clip tracker's block (the default clip, the tracked bodies, training's failure
        limits) and the window's layout."""
        block = super().contract()
        block["params"]["window"] = window_block(self.offsets.tolist())
        return block

    def episode_log(self, ids: torch.Tensor, terminated: torch.Tensor) -> dict:
        """The run's progress per clip: `Library/success/<clip>`, the share of the iteration's
        episodes of that clip that ended without a failure (at the clip's end or the time limit),
        and `Library/success` over all of them."""
        log = super().episode_log(ids, terminated)
        succeeded = (~terminated[ids]).float()
        clips = self.clip_id[ids]  # before the reset draws these envs' next clips
        for c in torch.unique(clips).tolist():
            log[f"Library/success/{self.clip_paths[c].stem}"] = succeeded[clips == c]
        log["Library/success"] = succeeded
        return log

    def state_dict(self) -> dict:
        return {"sampler": self.sampler.state_dict(), "clips": [str(p) for p in self.clip_paths]}


class UniversalTrackingTask(TrackingTask):
    """Track any clip of a library with one policy, commanded by a window of the reference."""

    def make_command(self) -> MotionLibraryCommand:
        return MotionLibraryCommand(self, self.task_cfg.motion)
