"""A clip's state at any time: linear interpolation between frames, slerp for quaternions.

`MotionLookup(clip, loop)` answers batches of times at once (numpy). Frame `i` sits at `i / fps`.

- `loop=False`: times before the first frame give the first frame, after the last give the last.
- `loop=True`: time wraps with the period `clip.duration_s` (first to last frame; a looping clip's
  last frame is its first frame again, one period on). Each whole period adds the clip's xy travel
  (last root position minus first) to root and body positions, so a looping walk keeps going forward
  instead of jumping back. Heading is not carried over: a clip that turns during one loop repeats
  from its start heading. z is never offset.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from legged_rl.motion import fk
from legged_rl.motion.clip import MotionClip, MotionError

_FRAME_SNAP = 1e-9
"""Fractional frame positions this close to a whole frame are that frame (exact at frame times)."""


@dataclass
class MotionState:
    """A clip's state at a batch of times; leading shape S is the shape of the times asked for.

    root_pos (S, 3), root_quat (S, 4) w x y z, joint_pos (S, J), root_lin_vel / root_ang_vel (S, 3),
    joint_vel (S, J), body_pos (S, B, 3), body_quat (S, B, 4) w x y z, body_lin_vel / body_ang_vel
    (S, B, 3); all world frame."""

    root_pos: np.ndarray
    root_quat: np.ndarray
    joint_pos: np.ndarray
    root_lin_vel: np.ndarray
    root_ang_vel: np.ndarray
    joint_vel: np.ndarray
    body_pos: np.ndarray
    body_quat: np.ndarray
    body_lin_vel: np.ndarray
    body_ang_vel: np.ndarray


_LINEAR = ("root_pos", "joint_pos", "root_lin_vel", "root_ang_vel", "joint_vel", "body_pos")
_LINEAR += ("body_lin_vel", "body_ang_vel")


class MotionLookup:
    """Interpolated state of `clip` at arbitrary times (seconds), vectorised over times."""

    def __init__(self, clip: MotionClip, loop: bool = False) -> None:
        self.clip, self.loop = clip, loop
        self.period_s = clip.duration_s
        travel = clip.root_pos[-1] - clip.root_pos[0]
        self.loop_offset = np.array([travel[0], travel[1], 0.0])
        """Root and body position offset added per whole period when looping, m."""

    def frame_position(self, t: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """For times `t`: frame index i0, next frame i1, blend weight in [0, 1), loops completed."""
        t = np.asarray(t, dtype=np.float64).reshape(-1)
        if not np.all(np.isfinite(t)):
            raise MotionError("motion lookup: times must be finite")
        last = self.clip.num_frames - 1
        loops = np.zeros_like(t)
        if self.loop and self.period_s > 0:
            loops = np.floor(t / self.period_s)
            t = t - loops * self.period_s
        x = np.clip(t * self.clip.fps, 0.0, float(last))
        near = np.rint(x)
        x = np.where(np.abs(x - near) < _FRAME_SNAP, near, x)
        i0 = np.minimum(np.floor(x).astype(np.int64), last)
        i1 = np.minimum(i0 + 1, last)
        return i0, i1, x - i0, loops

    def state(self, t: np.ndarray | float) -> MotionState:
        """State at time(s) `t`; shape S of `t` leads every array (a scalar gives unbatched arrays)."""
        shape = np.shape(t)
        i0, i1, alpha, loops = self.frame_position(t)
        c = self.clip
        out = {}
        for name in _LINEAR:
            arr = getattr(c, name)
            a = alpha.reshape((-1,) + (1,) * (arr.ndim - 1))
            out[name] = (1.0 - a) * arr[i0] + a * arr[i1]
        out["root_quat"] = fk.slerp(c.root_quat[i0], c.root_quat[i1], alpha)
        out["body_quat"] = fk.slerp(c.body_quat[i0], c.body_quat[i1], alpha[:, None])
        if self.loop:
            offset = loops[:, None] * self.loop_offset
            out["root_pos"] = out["root_pos"] + offset
            out["body_pos"] = out["body_pos"] + offset[:, None, :]
        return MotionState(**{k: v.reshape(shape + v.shape[1:]) for k, v in out.items()})


def resample(clip: MotionClip, fps: float) -> MotionClip:
    """The clip at another frame rate (e.g. the 50 Hz control rate), by `MotionLookup` (clamped).

    Frames at `j / fps` for every j with `j / fps <= duration_s` (so the new clip may end up to one
    new frame period before the old one). Everything is interpolated, body states included, not
    recomputed by FK: between 60 Hz frames the difference is of order a * dt^2 / 8 (about 1 mm at
    30 m/s^2), and no model is needed.
    """
    if not (np.isfinite(fps) and fps > 0):
        raise MotionError(f"resample: fps must be > 0, got {fps}")
    n = int(np.floor(clip.duration_s * fps + 1e-9)) + 1
    s = MotionLookup(clip, loop=False).state(np.arange(n) / fps)
    header = {**clip.header, "resampled_from_fps": clip.fps}
    return replace(clip, fps=fps, header=header, **vars(s))
