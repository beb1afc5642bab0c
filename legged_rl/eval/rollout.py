"""The one rollout loop every evaluation protocol runs: a policy drives a robot for some episodes
while a schedule sets the command and scorers take their measurements.

Each control step, in this order: the schedule sets the command; the policy observes and acts;
scorers' `before_step`; the physics steps; scorers' `after_step`; MCAP log and video frame; a push
when one is due; then the episode ends if the robot fell ("fell") or the schedule is done
("finished"), else after `max_steps` ("timeout").
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from legged_rl.eval.policy import Policy
from legged_rl.eval.robot import Robot
from legged_rl.eval.schedules import CommandSchedule
from legged_rl.eval.scorers import Scorer
from legged_rl.logging.mcap_log import McapLog


@dataclass
class Pushes:
    """Base-velocity kicks every `interval_steps` control steps, in a seeded random direction."""

    interval_steps: int
    speed_mps: float
    """Planar speed added to the base by each kick."""
    rng: np.random.Generator

    def due(self, steps_done: int) -> bool:
        return steps_done % self.interval_steps == 0

    def apply(self, robot: Robot) -> None:
        angle = self.rng.uniform(-np.pi, np.pi)
        robot.push(self.speed_mps * np.array([np.cos(angle), np.sin(angle)]))


@dataclass
class Episode:
    """How one episode went: its end, and each scorer's dict (in the scorers' order)."""

    index: int
    steps: int
    """Control steps simulated."""
    outcome: str
    """"fell", "finished" (the schedule's end reached) or "timeout"."""
    pushes: int
    survival_time_s: float
    scores: list[dict] = field(default_factory=list)

    @property
    def metrics(self) -> dict:
        """Every scorer's metrics in one dict."""
        return {k: v for score in self.scores for k, v in score.items()}


def rollout(
    policy: Policy,
    robot: Robot,
    schedule: CommandSchedule,
    scorers: list[Scorer],
    *,
    episodes: int,
    max_steps: int,
    pushes: Pushes | None = None,
    log: McapLog | None = None,
    video: VideoRecorder | None = None,
) -> list[Episode]:
    """Run `episodes` episodes of at most `max_steps` control steps; the video films the first."""
    dt = robot.contract.control_dt_s
    results, global_step = [], 0
    for index in range(episodes):
        robot.reset()
        policy.reset()
        schedule.reset(robot, index)
        for scorer in scorers:
            scorer.reset(robot)
        steps, kicks, outcome = 0, 0, "timeout"
        for step in range(max_steps):
            robot.command = np.array(schedule.command(step, robot), dtype=np.float64)
            action = policy.act(policy.observe(robot.state()))
            for scorer in scorers:
                scorer.before_step(robot, policy)
            robot.step(action)
            steps += 1
            global_step += 1
            for scorer in scorers:
                scorer.after_step(robot)
            if log is not None:
                log_step(log, robot, schedule, index, step, action, global_step)
            if video is not None and index == 0:
                video.maybe_capture(step, dt)
            if pushes is not None and pushes.due(steps):
                pushes.apply(robot)
                kicks += 1
            if robot.fallen():
                outcome = "fell"
                break
            if schedule.done(robot):
                outcome = "finished"
                break
        episode = Episode(index, steps, outcome, kicks, steps * dt)
        episode.scores = [scorer.score(episode) for scorer in scorers]
        results.append(episode)
    return results


def summarise(scorers: list[Scorer], episodes: list[Episode]) -> dict:
    """Every scorer's summary over the episodes, in the scorers' order."""
    summary = {}
    for k, scorer in enumerate(scorers):
        summary.update(scorer.summarise([e.scores[k] for e in episodes]))
    return summary


def log_step(
    log: McapLog,
    robot: Robot,
    schedule: CommandSchedule,
    episode: int,
    step: int,
    action: np.ndarray,
    global_step: int,
) -> None:
    """One control step as MCAP messages: base pose, joint positions, command, action."""
    t_ns = int(round(global_step * robot.contract.control_dt_s * 1e9))
    d, r = robot.data, robot.root_qpos
    head = {"episode": episode, "step": step}
    log.record(
        "/base_pose",
        {**head, "pos": d.qpos[r : r + 3].tolist(), "quat": d.qpos[r + 3 : r + 7].tolist()},
        log_time_ns=t_ns,
    )
    log.record(
        "/joint_pos",
        {**head, "names": robot.contract.joint_names, "q": d.qpos[robot.joints.qpos_adr].tolist()},
        log_time_ns=t_ns,
    )
    log.record("/command", {**head, **schedule.log_fields(robot.command)}, log_time_ns=t_ns)
    log.record("/action", {**head, "action": action.tolist()}, log_time_ns=t_ns)


class VideoRecorder:
    """MP4 of the first episode where offscreen rendering works; otherwise a note saying why not."""

    def __init__(
        self,
        robot: Robot,
        path: Path,
        fps: int,
        width: int = 320,
        height: int = 240,
        ghost: Callable[[], np.ndarray] | None = None,
    ) -> None:
        self.robot, self.path, self.fps = robot, path, fps
        self.ghost = ghost
        """Returns a qpos drawn as a translucent second robot in every frame (a tracker's reference)."""
        self._ghost_data = mujoco.MjData(robot.model) if ghost is not None else None
        self.frames: list[np.ndarray] = []
        self.note = "ok"
        try:
            self.renderer = mujoco.Renderer(robot.model, height, width)
            self.renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
            self.camera = mujoco.MjvCamera()
            self.camera.type = mujoco.mjtCamera.mjCAMERA_TRACKING
            self.camera.trackbodyid = int(robot.model.jnt_bodyid[0])
            self.camera.distance, self.camera.elevation, self.camera.azimuth = 1.2, -20.0, 135.0
            if ghost is not None:  # frame the robot and the reference a metre to its left
                self.camera.distance, self.camera.azimuth = 3.5, 120.0
        except Exception as err:  # no GL: the evaluation is still valid without a video
            self.renderer = None
            self.note = f"offscreen rendering unavailable: {str(err).splitlines()[0]}"

    def maybe_capture(self, step: int, control_dt_s: float) -> None:
        every = max(1, int(round(1.0 / (self.fps * control_dt_s))))
        if self.renderer is not None and step % every == 0:
            self.renderer.update_scene(self.robot.data, camera=self.camera)
            if self.ghost is not None:
                self._add_ghost()
            self.frames.append(self.renderer.render().copy())

    def _add_ghost(self) -> None:
        model, ghost, scene = self.robot.model, self._ghost_data, self.renderer.scene
        ghost.qpos[:] = self.ghost()
        mujoco.mj_kinematics(model, ghost)
        first = scene.ngeom
        option, perturb = mujoco.MjvOption(), mujoco.MjvPerturb()
        mujoco.mjv_addGeoms(model, ghost, option, perturb, mujoco.mjtCatBit.mjCAT_DYNAMIC, scene)
        for i in range(first, scene.ngeom):
            scene.geoms[i].rgba[:] = (0.3, 0.6, 1.0, 0.35)

    def finish(self) -> Path | None:
        if self.renderer is None or not self.frames:
            return None
        self.renderer.close()
        try:
            import imageio_ffmpeg

            h, w = self.frames[0].shape[:2]
            tmp = self.path.with_name(f".{self.path.stem}.tmp.mp4")
            writer = imageio_ffmpeg.write_frames(str(tmp), (w, h), fps=self.fps, macro_block_size=1)
            writer.send(None)
            for frame in self.frames:
                writer.send(np.ascontiguousarray(frame))
            writer.close()
            os.replace(tmp, self.path)
            return self.path
        except Exception as err:
            self.note = f"video encoding failed: {str(err).splitlines()[0]}"
            return None
