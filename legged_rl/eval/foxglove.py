"""The rollout's body poses as Foxglove `foxglove.FrameTransforms` messages (JSON encoding), so
`rollout.mcap` opens in Foxglove's 3D panel: one frame per MuJoCo body, each a child of "world".

The JSON schema follows Foxglove's published definition of FrameTransforms / FrameTransform
(https://docs.foxglove.dev/docs/visualization/message-schemas/frame-transforms); Foxglove
recognises the message by the schema name, `foxglove.FrameTransforms`.
"""

from __future__ import annotations

import functools

import mujoco
import numpy as np

from legged_rl.logging.mcap_log import McapLog

TRANSFORMS_TOPIC = "/tf"
WORLD_FRAME = "world"


def _numbers(title: str, axes: str) -> dict:
    return {"title": title, "type": "object", "properties": {a: {"type": "number"} for a in axes}}


_TIME = {
    "title": "time",
    "type": "object",
    "properties": {
        "sec": {"type": "integer", "minimum": 0},
        "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999},
    },
}
FRAME_TRANSFORM_SCHEMA = {
    "title": "foxglove.FrameTransform",
    "description": "A transform between two reference frames in 3D space",
    "type": "object",
    "properties": {
        "timestamp": _TIME,
        "parent_frame_id": {"type": "string"},
        "child_frame_id": {"type": "string"},
        "translation": _numbers("foxglove.Vector3", "xyz"),
        "rotation": _numbers("foxglove.Quaternion", "xyzw"),
    },
}
FRAME_TRANSFORMS_SCHEMA = {
    "title": "foxglove.FrameTransforms",
    "description": "An array of FrameTransform messages",
    "type": "object",
    "properties": {"transforms": {"type": "array", "items": FRAME_TRANSFORM_SCHEMA}},
}


def body_frame_ids(model: mujoco.MjModel) -> list[str]:
    """A frame id for every body but the world: its name, or `body<id>` where it has none."""
    names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, i) for i in range(1, model.nbody)]
    return [name or f"body{i}" for i, name in enumerate(names, start=1)]


def foxglove_time(t_ns: int) -> dict:
    return {"sec": int(t_ns // 1_000_000_000), "nsec": int(t_ns % 1_000_000_000)}


def frame_transforms(
    frame_ids: list[str], xpos: np.ndarray, xquat: np.ndarray, t_ns: int
) -> dict[str, list[dict]]:
    """A FrameTransforms message from world-frame body poses (MuJoCo's xpos, xquat with w first;
    row 0 is the world body and is skipped). Foxglove's quaternions put w last."""
    stamp = foxglove_time(t_ns)
    transforms = []
    poses = zip(frame_ids, xpos[1:].tolist(), xquat[1:].tolist(), strict=True)
    for frame_id, (x, y, z), (qw, qx, qy, qz) in poses:
        transforms.append(
            {
                "timestamp": stamp,
                "parent_frame_id": WORLD_FRAME,
                "child_frame_id": frame_id,
                "translation": {"x": x, "y": y, "z": z},
                "rotation": {"x": qx, "y": qy, "z": qz, "w": qw},
            }
        )
    return {"transforms": transforms}


@functools.lru_cache(maxsize=4)
def _scratch(model: mujoco.MjModel) -> tuple[mujoco.MjData, list[str]]:
    return mujoco.MjData(model), body_frame_ids(model)


def log_body_frames(log: McapLog, model: mujoco.MjModel, qpos: np.ndarray, t_ns: int) -> None:
    """Log every body's pose at `qpos` on TRANSFORMS_TOPIC.

    The poses come from forward kinematics on a scratch MjData, not the simulated one: after
    mj_step its xpos/xquat still describe the state before the last integration, one physics
    step behind qpos, and the simulation's own data is never touched here.
    """
    data, frame_ids = _scratch(model)
    data.qpos[:] = qpos
    mujoco.mj_kinematics(model, data)
    log.record(
        TRANSFORMS_TOPIC,
        frame_transforms(frame_ids, data.xpos, data.xquat, t_ns),
        schema=FRAME_TRANSFORMS_SCHEMA,
        log_time_ns=t_ns,
    )
