"""`MotionClip`: the one motion format the project writes and reads (an NPZ of named arrays).

Conventions: world frame z-up in metres, quaternions **w x y z**, joint angles in radians in the
order of `joint_names`, velocities in the world frame. Frame `i` is at time `i / fps`; the clip
lasts `(num_frames - 1) / fps` seconds (first to last frame).

On disk (`save`/`load`): one array per field below plus `header`, a 0-d string array holding the
header as JSON. `format_version` in the header is 1.
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from legged_rl.errors import one_line
from legged_rl.motion import fk
from legged_rl.motion.errors import MotionError  # here too: importers take it from the clip module

FORMAT_VERSION = 1
QUAT_NORM_TOL = 1e-3
"""How far from 1 a stored quaternion's norm may be."""
REQUIRED_HEADER = ("source", "licence", "attribution", "made_by", "robot_model")


_NAME_FIELDS = ("joint_names", "body_names")
_ARRAY_FIELDS = (
    "root_pos",
    "root_quat",
    "joint_pos",
    "root_lin_vel",
    "root_ang_vel",
    "joint_vel",
    "body_pos",
    "body_quat",
    "body_lin_vel",
    "body_ang_vel",
)


@dataclass(frozen=True, eq=False)  # numpy fields: identity equality
class MotionClip:
    """A robot motion: root and joint trajectories, their velocities, and body states from FK.

    Arrays are float64 and read-only; build a changed clip with `dataclasses.replace` or
    `from_joint_trajectory`. T frames, J joints, B bodies. Construction validates everything.
    """

    fps: float
    """Frames per second (> 0)."""
    joint_names: list[str]
    """Robot joint names, the column order of `joint_pos` and `joint_vel`."""
    root_pos: np.ndarray
    """(T, 3) floating-base position, m, world z-up."""
    root_quat: np.ndarray
    """(T, 4) floating-base orientation, unit quaternion **w x y z**, world frame."""
    joint_pos: np.ndarray
    """(T, J) joint angles, rad."""
    root_lin_vel: np.ndarray
    """(T, 3) floating-base linear velocity, m/s, world frame (finite differences of root_pos)."""
    root_ang_vel: np.ndarray
    """(T, 3) floating-base angular velocity, rad/s, **world** frame (MuJoCo's free-joint qvel holds
    it in the body frame)."""
    joint_vel: np.ndarray
    """(T, J) joint velocities, rad/s (finite differences of joint_pos)."""
    body_names: list[str]
    """Bodies of `body_*`, robot model order by default."""
    body_pos: np.ndarray
    """(T, B, 3) body origins, m, world frame."""
    body_quat: np.ndarray
    """(T, B, 4) body orientations, **w x y z**, world frame."""
    body_lin_vel: np.ndarray
    """(T, B, 3) body-origin linear velocities, m/s, world frame."""
    body_ang_vel: np.ndarray
    """(T, B, 3) body angular velocities, rad/s, world frame."""
    header: dict[str, Any] = field(default_factory=dict)
    """JSON-serialisable provenance: source, licence, attribution, made_by, robot_model,
    format_version (1), and anything a reader adds."""

    def __post_init__(self) -> None:
        set_ = object.__setattr__  # frozen: normalise types once, here
        set_(self, "fps", float(self.fps))
        for name in _NAME_FIELDS:
            set_(self, name, [str(n) for n in getattr(self, name)])
        for name in _ARRAY_FIELDS:
            arr = np.array(getattr(self, name), dtype=np.float64)
            arr.setflags(write=False)
            set_(self, name, arr)
        set_(self, "header", {**dict(self.header), "format_version": FORMAT_VERSION})
        self._validate()

    # --- properties --------------------------------------------------------------------------------

    @property
    def num_frames(self) -> int:
        return int(self.root_pos.shape[0])

    @property
    def duration_s(self) -> float:
        """Seconds from the first frame to the last: `(num_frames - 1) / fps`."""
        return (self.num_frames - 1) / self.fps

    @property
    def num_joints(self) -> int:
        return len(self.joint_names)

    # --- checks ------------------------------------------------------------------------------------

    def _validate(self) -> None:
        if not (np.isfinite(self.fps) and self.fps > 0):
            raise MotionError(f"fps must be > 0, got {self.fps}")
        t, j, b = self.num_frames, len(self.joint_names), len(self.body_names)
        if t < 1:
            raise MotionError("the clip has no frames")
        if len(set(self.joint_names)) != j:
            raise MotionError("joint_names has duplicates")
        expected = {
            "root_pos": (t, 3),
            "root_quat": (t, 4),
            "joint_pos": (t, j),
            "root_lin_vel": (t, 3),
            "root_ang_vel": (t, 3),
            "joint_vel": (t, j),
            "body_pos": (t, b, 3),
            "body_quat": (t, b, 4),
            "body_lin_vel": (t, b, 3),
            "body_ang_vel": (t, b, 3),
        }
        for name, shape in expected.items():
            arr = getattr(self, name)
            if arr.shape != shape:
                raise MotionError(f"{name} has shape {arr.shape}, expected {shape}")
            if not np.all(np.isfinite(arr)):
                frame = int(np.argwhere(~np.isfinite(arr))[0, 0])
                raise MotionError(f"{name} has a NaN or inf value at frame {frame}")
        for name in ("root_quat", "body_quat"):
            _check_unit(getattr(self, name), name)
        missing = [k for k in REQUIRED_HEADER if k not in self.header]
        if missing:
            raise MotionError(f"header lacks {', '.join(missing)}")
        try:
            json.dumps(self.header)
        except (TypeError, ValueError) as err:
            raise MotionError(f"header is not JSON-serialisable: {err}") from None

    # --- files -------------------------------------------------------------------------------------

    def save(self, path: str | Path) -> Path:
        """Write the clip as an NPZ, atomically (`.<name>.tmp.npz` beside it, then a rename)."""
        path = Path(path)
        if path.suffix != ".npz":
            raise MotionError(f"{path}: a clip is saved as .npz")
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.stem}.tmp.npz")
        arrays: dict[str, np.ndarray] = {name: getattr(self, name) for name in _ARRAY_FIELDS}
        arrays.update({name: np.array(getattr(self, name), dtype=str) for name in _NAME_FIELDS})
        arrays["fps"] = np.array(self.fps)
        arrays["header"] = np.array(json.dumps(self.header, sort_keys=True))
        try:
            with open(tmp, "wb") as f:
                np.savez_compressed(f, **arrays)
            os.replace(tmp, path)
        finally:
            tmp.unlink(missing_ok=True)
        return path

    @classmethod
    def load(cls, path: str | Path) -> MotionClip:
        """Read and validate a clip written by `save`; any problem is a one-line `MotionError`."""
        return load_clip(path)

    # --- building ----------------------------------------------------------------------------------

    @classmethod
    def from_joint_trajectory(
        cls,
        model: Any,
        fps: float,
        root_pos: np.ndarray,
        root_quat: np.ndarray,
        joint_pos: np.ndarray,
        joint_names: Sequence[str],
        header: dict[str, Any],
        body_names: Sequence[str] | None = None,
    ) -> MotionClip:
        """The module function `from_joint_trajectory`, as a constructor."""
        return from_joint_trajectory(
            model, fps, root_pos, root_quat, joint_pos, joint_names, header, body_names
        )


def _check_unit(q: np.ndarray, name: str) -> None:
    """`MotionError` at the first frame where a quaternion's norm is off 1 by more than the tolerance."""
    norms = np.linalg.norm(q, axis=-1).reshape(q.shape[0], -1)  # (T, quaternions in a frame)
    err = np.abs(norms - 1.0)
    if err.size and err.max() > QUAT_NORM_TOL:
        frame = int(np.argmax(err.max(axis=1) > QUAT_NORM_TOL))
        norm = float(norms[frame, np.argmax(err[frame])])
        raise MotionError(
            f"{name} is not a unit quaternion at frame {frame} (norm {norm:.4g}, tolerance {QUAT_NORM_TOL})"
        )


def load_clip(path: str | Path) -> MotionClip:
    """Read and validate a `MotionClip` NPZ. Raises `MotionError` naming the file and the problem."""
    path = Path(path)
    if not path.is_file():
        raise MotionError(f"{path}: no such file")
    try:
        with np.load(path, allow_pickle=False) as npz:
            arrays = {k: npz[k] for k in npz.files}
    except Exception as err:  # not a zip, truncated, pickled objects
        raise MotionError(f"{path}: not a readable NPZ ({one_line(err)})") from None
    if "header" not in arrays:
        raise MotionError(f"{path}: no 'header' entry: not a legged_rl motion clip")
    try:
        header = json.loads(str(arrays["header"]))
    except ValueError as err:
        raise MotionError(f"{path}: header is not JSON ({one_line(err)})") from None
    if not isinstance(header, dict):
        raise MotionError(f"{path}: header is not a JSON object")
    version = header.get("format_version")
    if version != FORMAT_VERSION:
        raise MotionError(f"{path}: format_version {version!r}, this reader knows {FORMAT_VERSION}")
    names = {f.name for f in fields(MotionClip)} - {"header"}
    missing = sorted(names - set(arrays))
    if missing:
        raise MotionError(f"{path}: missing array(s) {', '.join(missing)}")
    kwargs: dict[str, Any] = {"header": header}
    try:
        kwargs["fps"] = float(arrays["fps"])
        for name in _NAME_FIELDS:
            kwargs[name] = [str(n) for n in np.atleast_1d(arrays[name])] if arrays[name].size else []
        for name in _ARRAY_FIELDS:
            kwargs[name] = arrays[name]
        return MotionClip(**kwargs)
    except MotionError as err:
        raise MotionError(f"{path}: {err}") from None
    except (TypeError, ValueError) as err:  # e.g. a string where numbers belong
        raise MotionError(f"{path}: {one_line(err)}") from None


def from_joint_trajectory(
    model: Any,
    fps: float,
    root_pos: np.ndarray,
    root_quat: np.ndarray,
    joint_pos: np.ndarray,
    joint_names: Sequence[str],
    header: dict[str, Any],
    body_names: Sequence[str] | None = None,
) -> MotionClip:
    """A full clip from a root and joint trajectory: finite-difference velocities, then MuJoCo FK.

    model: a `mujoco.MjModel` of the robot (no scene needed), or a model path as in config
    (`pkg://...`), which also fills `header["robot_model"]` when absent. root_pos (T, 3) m, root_quat
    (T, 4) **w x y z** (normalised here; each must be unit within 1e-3), joint_pos (T, J) rad.
    `body_names` None: every body of the model except the world.
    """
    header = dict(header)
    if isinstance(model, str | Path):
        from legged_rl.motion.data import load_model

        header.setdefault("robot_model", str(model))
        model = load_model(str(model))
    root_pos = np.asarray(root_pos, dtype=np.float64)
    root_quat = np.asarray(root_quat, dtype=np.float64)
    joint_pos = np.asarray(joint_pos, dtype=np.float64)
    t = root_pos.shape[0] if root_pos.ndim else 0
    if not (np.isfinite(fps) and fps > 0):
        raise MotionError(f"fps must be > 0, got {fps}")
    if t < 1:
        raise MotionError("the trajectory has no frames")
    if root_pos.shape != (t, 3) or root_quat.shape != (t, 4) or joint_pos.shape != (t, len(joint_names)):
        raise MotionError(
            f"shapes root_pos {root_pos.shape}, root_quat {root_quat.shape}, joint_pos {joint_pos.shape} "
            f"do not fit {t} frames of 3, 4 and {len(joint_names)} values"
        )
    for name, arr in (("root_pos", root_pos), ("root_quat", root_quat), ("joint_pos", joint_pos)):
        if not np.all(np.isfinite(arr)):
            raise MotionError(
                f"{name} has a NaN or inf value at frame {int(np.argwhere(~np.isfinite(arr))[0, 0])}"
            )
    _check_unit(root_quat, "root_quat")
    root_quat = fk.quat_normalize(root_quat)
    dt = 1.0 / fps
    root_lin_vel = fk.finite_difference(root_pos, dt)
    root_ang_vel = fk.angular_velocity(root_quat, dt)
    joint_vel = fk.finite_difference(joint_pos, dt)
    bodies = fk.forward_kinematics(
        model, root_pos, root_quat, joint_pos, joint_names, body_names, root_lin_vel, root_ang_vel, joint_vel
    )
    return MotionClip(
        fps=fps,
        joint_names=list(joint_names),
        root_pos=root_pos,
        root_quat=root_quat,
        joint_pos=joint_pos,
        root_lin_vel=root_lin_vel,
        root_ang_vel=root_ang_vel,
        joint_vel=joint_vel,
        body_names=bodies.names,
        body_pos=bodies.pos,
        body_quat=bodies.quat,
        body_lin_vel=bodies.lin_vel,
        body_ang_vel=bodies.ang_vel,
        header=header,
    )


def with_header(clip: MotionClip, **updates: Any) -> MotionClip:
    """The same clip with header entries added or replaced."""
    return replace(clip, header={**clip.header, **updates})
