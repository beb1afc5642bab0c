"""Render a robot clip to MP4 with MuJoCo's offscreen renderer (kinematic playback, no physics).

Headless by default: importing `legged_rl` sets `MUJOCO_GL=egl` unless it is already set (which only
works when that happens before `mujoco` is first imported). Software EGL renders a 640x480 frame in
~0.1-0.3 s on 2 CPU cores with shadows and floor reflections off. A camera tracks the floating base.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from legged_rl.motion import fk
from legged_rl.motion.clip import MotionClip, MotionError
from legged_rl.motion.lookup import MotionLookup


@dataclass(frozen=True)
class RenderSettings:
    """Video settings of `render_clip`."""

    fps: float = 30.0
    """Video frame rate; the clip is sampled at these times."""
    width: int = 640
    height: int = 480
    camera_distance_m: float = 3.0
    camera_elevation_deg: float = -15.0
    camera_azimuth_deg: float = 135.0


def render_clip(
    clip: MotionClip, scene: mujoco.MjModel, out: str | Path, settings: RenderSettings | None = None
) -> Path:
    """Write `clip` played on `scene` (the robot with a floor and lights) as an MP4 at `out`,
    atomically. `MotionError` when offscreen rendering is unavailable or joints do not fit."""
    s = settings or RenderSettings()
    out = Path(out)
    jids = fk.joint_ids(scene, clip.joint_names)
    adr, root = scene.jnt_qposadr[jids], fk.free_joint_qpos_adr(scene)
    times = np.arange(int(np.floor(clip.duration_s * s.fps + 1e-9)) + 1) / s.fps
    state = MotionLookup(clip, loop=False).state(times)
    scene.vis.global_.offwidth = max(int(scene.vis.global_.offwidth), s.width)
    scene.vis.global_.offheight = max(int(scene.vis.global_.offheight), s.height)
    data = mujoco.MjData(scene)
    try:
        renderer = mujoco.Renderer(scene, s.height, s.width)
    except Exception as err:  # no GL on this machine
        raise MotionError(f"offscreen rendering unavailable: {str(err).splitlines()[0]}") from None
    import imageio_ffmpeg

    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.stem}.tmp{out.suffix or '.mp4'}")
    try:
        renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0  # the two slow passes in software GL
        renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
        camera = mujoco.MjvCamera()
        camera.type = mujoco.mjtCamera.mjCAMERA_TRACKING
        camera.trackbodyid = int(
            scene.jnt_bodyid[np.flatnonzero(scene.jnt_type == mujoco.mjtJoint.mjJNT_FREE)[0]]
        )
        camera.distance = s.camera_distance_m
        camera.elevation, camera.azimuth = s.camera_elevation_deg, s.camera_azimuth_deg
        writer = imageio_ffmpeg.write_frames(
            str(tmp), (s.width, s.height), fps=s.fps, macro_block_size=1, ffmpeg_log_level="error"
        )
        writer.send(None)
        for i in range(len(times)):
            data.qpos[:] = scene.qpos0
            data.qpos[root : root + 3] = state.root_pos[i]
            data.qpos[root + 3 : root + 7] = state.root_quat[i]
            data.qpos[adr] = state.joint_pos[i]
            mujoco.mj_forward(scene, data)
            renderer.update_scene(data, camera=camera)
            writer.send(np.ascontiguousarray(renderer.render()))
        writer.close()
        os.replace(tmp, out)
    finally:
        renderer.close()
        tmp.unlink(missing_ok=True)
    return out
