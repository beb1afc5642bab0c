"""The eval video: the first episode filmed by a camera that follows the robot, over a checker
floor, with the episode time and (for velocity policies) commanded against measured velocity on
every frame.

Rendering never touches the physics: the renderer draws its own copy of the model (the same MJCF
and terrain recompiled with a textured floor) from its own MjData, posed from the robot's qpos
each frame. Where offscreen GL is missing, the evaluation still runs and `note` says why there is
no video. Frames go to ffmpeg as they are rendered, so a long episode does not sit in memory.
"""

from __future__ import annotations

import contextlib
import copy
import os
from collections import deque
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from legged_rl.eval import hud
from legged_rl.eval.robot import Robot
from legged_rl.sim.model import ModelError, build_model
from legged_rl.terms.quat import yaw_angle

FLOOR_NAME = "legged_rl_video_floor"
VELOCITY_RANGE_KEYS = ("lin_vel_x", "lin_vel_y", "ang_vel_yaw")


@dataclass(frozen=True)
class VideoLook:
    """How the video looks; the defaults are what `legged-rl eval` films."""

    floor_square_m: float = 0.5
    """Side of one checker square: big enough to read, small enough that walking visibly passes some."""
    camera_elevation_deg: float = -20.0
    camera_azimuth_deg: float = 135.0
    """135°: from the robot's front right, a 3/4 view of a robot that starts facing +x."""
    framing: float = 3.6
    """Camera distance over the radius of what is filmed (the robot, and a tracker's reference)."""
    follow_time_constant_s: float = 0.2
    """The camera's look-at point follows the base through a first-order filter: no gait bobbing."""
    heading_time_constant_s: float = 0.5
    """Filter on the camera's turn with the robot's heading: the view stays 3/4 while a turn still
    shows (the floor swings past)."""
    antialias_samples: int = 4
    """Multisampling of the offscreen buffer: 0 renders ~2.5x faster in software GL, with jagged
    edges."""
    velocity_window_s: float = 0.2
    """The HUD's measured velocity is the mean over this window, so the gait's ripple does not
    make the numbers flicker."""


def add_sky(spec: mujoco.MjSpec) -> None:
    """A blue gradient sky where the model has none (MuJoCo's default background is black)."""
    if any(t.type == mujoco.mjtTexture.mjTEXTURE_SKYBOX for t in spec.textures):
        return
    spec.add_texture(
        name=f"{FLOOR_NAME}_sky",
        type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
        rgb1=[0.62, 0.76, 0.90],
        rgb2=[0.20, 0.30, 0.45],
        width=64,
        height=384,
    )


def add_checker_floor(spec: mujoco.MjSpec, square_m: float) -> None:
    """Give every floor geom of the world body (planes and height fields) a checker material."""
    floor_types = (mujoco.mjtGeom.mjGEOM_PLANE, mujoco.mjtGeom.mjGEOM_HFIELD)
    floors = [g for g in spec.worldbody.geoms if g.type in floor_types]
    if not floors:
        return
    spec.add_texture(
        name=FLOOR_NAME,
        type=mujoco.mjtTexture.mjTEXTURE_2D,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
        rgb1=[0.78, 0.80, 0.83],
        rgb2=[0.56, 0.60, 0.66],
        mark=mujoco.mjtMark.mjMARK_EDGE,
        markrgb=[0.35, 0.37, 0.42],
        width=256,
        height=256,
    )
    material = spec.add_material(name=FLOOR_NAME, texuniform=True, reflectance=0.0)
    material.texrepeat = [1.0 / (2.0 * square_m)] * 2  # the builtin checker is 2x2 squares
    material.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = FLOOR_NAME
    for geom in floors:
        geom.material = FLOOR_NAME
        geom.rgba = [1.0, 1.0, 1.0, 1.0]  # a geom's rgba tints its texture


def render_model(robot: Robot, look: VideoLook) -> mujoco.MjModel:
    """The robot's model recompiled with the checker floor, for the renderer alone.

    Materials add no bodies, geoms or dofs, so the robot's qpos poses it; a file that does not
    rebuild the same way is filmed on a copy of the physics model instead (its own floor).
    """

    def edit(spec: mujoco.MjSpec) -> None:
        if robot.terrain is not None:
            robot.terrain.add_to_spec(spec)
        add_checker_floor(spec, look.floor_square_m)
        add_sky(spec)

    physics = robot.model
    try:
        model = build_model(robot.model_path, edit=edit)
    except (ModelError, ValueError):
        model = None
    if model is None or (model.nq, model.nbody, model.ngeom) != (physics.nq, physics.nbody, physics.ngeom):
        model = copy.deepcopy(physics)
    return model


class FollowCamera:
    """A free camera at a fixed elevation whose look-at point trails a target and, given a heading,
    whose azimuth trails the robot's heading (else stays fixed in the world)."""

    def __init__(self, look: VideoLook, frame_dt_s: float) -> None:
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        self.camera.elevation, self.camera.azimuth = look.camera_elevation_deg, look.camera_azimuth_deg
        self.look = look
        self.gain = 1.0 - np.exp(-frame_dt_s / look.follow_time_constant_s)
        self.heading_gain = 1.0 - np.exp(-frame_dt_s / look.heading_time_constant_s)
        self.heading = 0.0
        self.started = False

    def follow(self, target: np.ndarray, radius_m: float, heading: float | None = None) -> mujoco.MjvCamera:
        if not self.started:  # the first frame sets the distance and starts on the target
            self.camera.lookat[:] = target
            self.camera.distance = max(self.look.framing * radius_m, 0.5)
            self.heading = heading or 0.0
            self.started = True
        self.camera.lookat[:] += self.gain * (target - self.camera.lookat)
        if heading is not None:
            turn = (heading - self.heading + np.pi) % (2 * np.pi) - np.pi  # the short way round
            self.heading += self.heading_gain * turn
            self.camera.azimuth = self.look.camera_azimuth_deg + np.degrees(self.heading)
        return self.camera


def filmed_radius(model: mujoco.MjModel, data: mujoco.MjData, centre: np.ndarray) -> float:
    """Radius about `centre` of a sphere around every geom not fixed to the world."""
    moving = model.geom_bodyid != 0
    if not moving.any():
        return 1.0
    reach = np.linalg.norm(data.geom_xpos[moving] - centre, axis=1) + model.geom_rbound[moving]
    return float(reach.max())


def map_attention_markers(policy, robot: Robot) -> Callable[[], tuple[np.ndarray, np.ndarray] | None] | None:
    """The `markers` of a policy that outputs its weights over the map (`diagnostics.map_attention`):
    its last weights at the points of the map it read; None for any other policy."""
    if "map_attention" not in policy.contract.diagnostics or robot.map_caster is None:
        return None

    def markers() -> tuple[np.ndarray, np.ndarray] | None:
        if policy.map_attention is None:  # no step taken yet
            return None
        known = robot.map_caster.last_hit
        return robot.map_caster.last_points[known], policy.map_attention[known]

    return markers


@contextlib.contextmanager
def aborted_on_error(video: VideoRecorder | None) -> Iterator[None]:
    """Around a filmed rollout: if it fails, the video's encoder stops and its partial file goes."""
    try:
        yield
    except BaseException:
        if video is not None:
            video.abort()
        raise


def video_partial(path: Path) -> Path:
    """Where the video is encoded before its rename: hidden, and ending in .mp4 for ffmpeg."""
    return path.with_name(f".{path.stem}.tmp.mp4")


class VideoRecorder:
    """MP4 of the first episode where offscreen rendering works; otherwise a note saying why not."""

    def __init__(
        self,
        robot: Robot,
        path: Path,
        fps: int,
        width: int = 640,
        height: int = 480,
        ghost: Callable[[], np.ndarray] | None = None,
        look: VideoLook | None = None,
        markers: Callable[[], tuple[np.ndarray, np.ndarray] | None] | None = None,
    ) -> None:
        self.robot, self.path, self.fps = robot, Path(path), fps
        self.look = look or VideoLook()
        self.ghost = ghost
        """Returns a qpos drawn as a translucent second robot in every frame (a tracker's reference)."""
        self.markers = markers
        """Returns (points (P, 3), weights (P,)) drawn as dots, larger and redder where the weight is
        higher (an attention policy's map weights: `map_attention_markers`), or None for none."""
        self.note = "ok"
        self.frames_written = 0
        self._size = (width, height)
        self._writer = None
        self._tmp = video_partial(self.path)
        self._measured: deque[np.ndarray] = deque()
        self._velocity_hud = robot.contract.command_kind == "velocity"
        self._limits = self._gauge_limits()
        self.camera = FollowCamera(self.look, 1.0 / fps)
        try:
            self.model = render_model(robot, self.look)
            self.model.vis.global_.offwidth = max(int(self.model.vis.global_.offwidth), width)
            self.model.vis.global_.offheight = max(int(self.model.vis.global_.offheight), height)
            self.model.vis.quality.offsamples = self.look.antialias_samples
            self.renderer = mujoco.Renderer(self.model, height, width)
        except Exception as err:  # no GL: the evaluation is still valid without a video
            self.renderer = None
            self.note = f"offscreen rendering unavailable: {str(err).splitlines()[0]}"
            return
        # Shadows and reflections are the two slow passes of software GL.
        self.renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
        self.renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
        self._data = mujoco.MjData(self.model)
        self._ghost_data = mujoco.MjData(self.model) if ghost is not None else None

    def _gauge_limits(self) -> np.ndarray:
        """Half-range of each HUD gauge: the trained command range with a quarter to spare."""
        params = self.robot.contract.command_params
        reach = [max((abs(v) for v in params.get(key, [1.0])), default=1.0) for key in VELOCITY_RANGE_KEYS]
        return 1.25 * np.maximum(reach, 0.25)

    def maybe_capture(self, step: int, control_dt_s: float) -> None:
        """Called after every control step of the filmed episode; writes the frames now due.

        Frame k shows the control step nearest its time k/fps, so the video plays in real time
        whatever the ratio of control rate to frame rate.
        """
        if self.renderer is None or self.note != "ok":
            return
        time_s = (step + 1) * control_dt_s
        self._remember_velocity(control_dt_s)
        # Frames k with k/fps up to half a control step past now are due (frame 0 at the first step).
        due = int(np.floor((time_s + 0.5 * control_dt_s) * self.fps + 1e-9)) + 1 - self.frames_written
        if due > 0:
            frame = self._render(time_s)
            for _ in range(due):
                self._send(frame)

    def _remember_velocity(self, control_dt_s: float) -> None:
        lin, yaw_rate = self.robot.base_velocity()
        self._measured.append(np.array([lin[0], lin[1], yaw_rate]))
        window = max(1, int(round(self.look.velocity_window_s / control_dt_s)))
        while len(self._measured) > window:
            self._measured.popleft()

    def _render(self, time_s: float) -> np.ndarray:
        m, d = self.model, self._data
        d.qpos[:] = self.robot.data.qpos
        d.mocap_pos[:], d.mocap_quat[:] = self.robot.data.mocap_pos, self.robot.data.mocap_quat
        mujoco.mj_fwdPosition(m, d)
        centre = d.xpos[self.robot.model.jnt_bodyid[0]].copy()
        if self._ghost_data is not None:
            self._ghost_data.qpos[:] = self.ghost()
            mujoco.mj_fwdPosition(m, self._ghost_data)
            centre = 0.5 * (centre + self._ghost_data.xpos[self.robot.model.jnt_bodyid[0]])
        radius = filmed_radius(m, d, centre)
        if self._ghost_data is not None:
            radius = max(radius, filmed_radius(m, self._ghost_data, centre))
        # A tracker's reference stands a metre to the robot's left in the world: keep the world view.
        heading = (
            float(yaw_angle(d.xquat[self.robot.model.jnt_bodyid[0]])) if self._ghost_data is None else None
        )
        self.renderer.update_scene(d, camera=self.camera.follow(centre, radius, heading))
        if self._ghost_data is not None:
            self._add_ghost()
        if self.markers is not None:
            self._add_markers()
        frame = self.renderer.render().copy()
        self._draw_hud(frame, time_s)
        return frame

    def _add_ghost(self) -> None:
        scene = self.renderer.scene
        first = scene.ngeom
        option, perturb, dynamic = mujoco.MjvOption(), mujoco.MjvPerturb(), mujoco.mjtCatBit.mjCAT_DYNAMIC
        mujoco.mjv_addGeoms(self.model, self._ghost_data, option, perturb, dynamic, scene)
        for i in range(first, scene.ngeom):
            scene.geoms[i].rgba[:] = (0.3, 0.6, 1.0, 0.35)

    def _add_markers(self) -> None:
        drawn = self.markers()
        if drawn is None:
            return
        points, weights = drawn
        scene = self.renderer.scene
        share = weights / max(float(weights.max()), 1e-12)  # 1 at the point it looks at most
        for point, w in zip(points, share, strict=True):
            if scene.ngeom >= scene.maxgeom:
                break
            radius = 0.006 + 0.018 * float(np.sqrt(w))
            rgba = np.array([0.2 + 0.8 * w, 0.7 * (1.0 - w), 1.0 - w, 0.35 + 0.65 * w], dtype=np.float32)
            mujoco.mjv_initGeom(
                scene.geoms[scene.ngeom],
                mujoco.mjtGeom.mjGEOM_SPHERE,
                np.array([radius, 0.0, 0.0]),
                point + np.array([0.0, 0.0, radius]),
                np.eye(3).reshape(-1),
                rgba,
            )
            scene.ngeom += 1

    def _draw_hud(self, frame: np.ndarray, time_s: float) -> None:
        if self._velocity_hud:
            if not self._measured:  # a frame drawn before any step was measured
                self._remember_velocity(self.robot.contract.control_dt_s)
            measured = np.mean(self._measured, axis=0)
            hud.draw_velocity_hud(frame, time_s, self.robot.command, measured, self._limits)
        else:
            hud.draw_time_hud(frame, time_s, "blue: reference" if self.ghost is not None else "")

    def _send(self, frame: np.ndarray) -> None:
        if self.note != "ok":
            return
        try:
            if self._writer is None:
                self._writer = self._open_writer()
            self._writer.send(np.ascontiguousarray(frame))
            self.frames_written += 1
        except Exception as err:
            self.note = f"video encoding failed: {str(err).splitlines()[0]}"

    def _open_writer(self):
        import imageio_ffmpeg

        writer = imageio_ffmpeg.write_frames(
            str(self._tmp), self._size, fps=self.fps, macro_block_size=1, ffmpeg_log_level="error"
        )
        writer.send(None)  # starts ffmpeg
        return writer

    def abort(self) -> None:
        """The rollout failed: stop the encoder and delete the partial file."""
        self.note = "the evaluation failed"
        self.finish()

    def finish(self) -> Path | None:
        """Close the file and move it into place; None where there is no video (see `note`)."""
        if self.renderer is not None:
            self.renderer.close()
            self.renderer = None
        writer, self._writer = self._writer, None  # closed once, whatever happens
        try:
            if writer is None:
                return None
            writer.close()
            if self.note == "ok" and self.frames_written:
                os.replace(self._tmp, self.path)
                return self.path
        except Exception as err:
            self.note = f"video encoding failed: {str(err).splitlines()[0]}"
        finally:
            self._tmp.unlink(missing_ok=True)
        return None
