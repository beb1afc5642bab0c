"""The one rollout loop every evaluation protocol runs: a policy drives a robot for some episodes
while a schedule sets the command and scorers take their measurements.

Each control step, in this order: the schedule sets the command; the policy observes and acts;
scorers' `before_step`; the physics steps; scorers' `after_step`; MCAP log and video frame; a push
when one is due; then the episode ends if the robot fell ("fell") or the schedule is done
("finished"), else after `max_steps` ("timeout").

One step index t runs through the loop (0 = the episode's first control step): the schedule, the
policy (a motion prompt's z row), the scorers, the log and the video all read that t, each hook of
a step the same one, so an offset between them is a choice stated where it is made (a motion
prompt's z_t aims at frame t + 1: `prompt_motion.py`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from legged_rl.eval.episode import Episode
from legged_rl.eval.foxglove import log_body_frames
from legged_rl.eval.policy import Policy
from legged_rl.eval.robot import Robot
from legged_rl.eval.schedules import CommandSchedule
from legged_rl.eval.scorers import Scorer
from legged_rl.eval.video import VideoRecorder
from legged_rl.logging.mcap_log import McapLog


@dataclass
class Pushes:
    """Base-velocity kicks every `interval_steps` control steps, in a seeded random direction."""

    interval_steps: int
    speed_mps: float
    """Planar speed added to the base by each kick."""
    rng: np.random.Generator

    def reseed(self, rng: np.random.Generator) -> None:
        """An episode's own stream of kick directions (see `rollout`)."""
        self.rng = rng

    def due(self, steps_done: int) -> bool:
        return steps_done % self.interval_steps == 0

    def apply(self, robot: Robot) -> None:
        angle = self.rng.uniform(-np.pi, np.pi)
        robot.push(self.speed_mps * np.array([np.cos(angle), np.sin(angle)]))


def episode_streams(seed: int, episode: int) -> tuple[np.random.Generator, np.random.Generator]:
    """Episode `episode`'s own random streams, for its commands and for its pushes: the same
    whatever happened in the episodes before it."""
    commands, pushes = np.random.SeedSequence([seed, episode]).spawn(2)
    return np.random.default_rng(commands), np.random.default_rng(pushes)


def rollout(
    policy: Policy,
    robot: Robot,
    schedule: CommandSchedule,
    scorers: list[Scorer],
    *,
    episodes: int,
    max_steps: int,
    seed: int = 0,
    pushes: Pushes | None = None,
    log: McapLog | None = None,
    video: VideoRecorder | None = None,
) -> list[Episode]:
    """Run `episodes` episodes of at most `max_steps` control steps; the video films the first.
    Each episode draws its commands and pushes from its own streams, seeded by (`seed`, index)."""
    dt = robot.contract.control_dt_s
    results, global_step = [], 0
    for index in range(episodes):
        command_rng, push_rng = episode_streams(seed, index)
        schedule.reseed(command_rng)
        if pushes is not None:
            pushes.reseed(push_rng)
        robot.reset()
        policy.reset()
        schedule.reset(robot, index)
        for scorer in scorers:
            scorer.reset(robot)
        steps, kicks, outcome = 0, 0, "timeout"
        for step in range(max_steps):
            robot.command = np.array(schedule.command(step, robot), dtype=np.float64)
            action = policy.act(policy.observe(robot.state()), step)
            for scorer in scorers:
                scorer.before_step(robot, policy, step)
            robot.step(action)
            steps = step + 1  # simulated so far
            global_step += 1
            for scorer in scorers:
                scorer.after_step(robot, step)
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
        episode = Episode(index, steps, outcome, kicks, steps * dt, exploded=robot.exploded)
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
    """One control step as MCAP messages: base pose, joint positions, command, action, and every
    body's pose as Foxglove frame transforms (for its 3D panel)."""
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
    log.record("/command", {**head, **schedule.log_fields(robot.command, step)}, log_time_ns=t_ns)
    log.record("/action", {**head, "action": action.tolist()}, log_time_ns=t_ns)
    log_body_frames(log, robot.model, d.qpos, t_ns)
