"""The sim2sim evaluator: an exported policy in plain MuJoCo C, one env, onnxruntime, no torch.

Everything it needs comes from the ONNX metadata contract (`legged_rl/contract/`): the policy
(`policy.py`) rebuilds its observations term by term, the robot (`robot.py`) maps joints by name
and imposes the contract's PD law, and one loop (`rollout.py`) runs every protocol. The plain
evaluation here commands the policy with its command kind's schedule (velocity: seeded random
commands from the ranges it trained with) and scores it with that kind's scorer plus survival,
effort and estimate errors. Same seed, same report.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from legged_rl.atomic import atomic_output, atomic_write_json, partial_path
from legged_rl.contract.rules import MAX_DURATION_S, MAX_EPISODES, ContractError, is_int, is_number
from legged_rl.contract.schema import Contract
from legged_rl.errors import UserError
from legged_rl.eval import observations as eval_obs
from legged_rl.eval.kinds import command_kind
from legged_rl.eval.motion import MotionSchedule, params_with_clip
from legged_rl.eval.perturbation import Perturbation
from legged_rl.eval.policy import Policy, load_policy
from legged_rl.eval.prompt import GOAL_THRESHOLD, prompt_params, prompt_z
from legged_rl.eval.robot import Robot, contract_model
from legged_rl.eval.rollout import VideoRecorder, rollout, summarise
from legged_rl.eval.scorers import EffortScorer, EstimateScorer, SurvivalScorer, estimate_errors
from legged_rl.eval.video import aborted_on_error, map_attention_markers, video_partial
from legged_rl.logging.mcap_log import McapLog
from legged_rl.sim.model import PACKAGE_SCHEME, REPO_ROOT, ModelError
from legged_rl.terrain import TerrainGrid

TRACKER_KINDS = ("motion", "motion_window")
"""The command kinds that track a reference clip: they run on the robot's sim2sim target and take
`--motion CLIP`."""


class Sim2Sim:
    """A policy and the robot it drives, stepped by hand: `reset`, then `observe` / `act` / `step`
    each control step (what the lockstep tests and a deployment sketch need). A thin facade over
    `Policy` and `Robot`; the protocols use those through `rollout`."""

    def __init__(
        self,
        policy_path: Path,
        model_path: str | Path | None = None,
        terrain: TerrainGrid | None = None,
        perturbation: Perturbation | None = None,
    ) -> None:
        self.policy = Policy(Path(policy_path))
        self.robot = Robot(self.policy.contract, model_path, terrain, perturbation)

    @property
    def contract(self) -> Contract:
        return self.policy.contract

    @property
    def model(self) -> mujoco.MjModel:
        return self.robot.model

    @property
    def data(self) -> mujoco.MjData:
        return self.robot.data

    @property
    def model_path(self) -> Path:
        return self.robot.model_path

    @property
    def joints(self):
        return self.robot.joints

    @property
    def command(self) -> np.ndarray:
        return self.robot.command

    @command.setter
    def command(self, value: np.ndarray) -> None:
        self.robot.command = value

    @property
    def last_action(self) -> np.ndarray:
        return self.robot.last_action

    @last_action.setter
    def last_action(self, value: np.ndarray) -> None:
        self.robot.last_action = value

    @property
    def step_count(self) -> int:
        return self.robot.step_count

    @step_count.setter
    def step_count(self, value: int) -> None:
        self.robot.step_count = value

    @property
    def estimate(self) -> np.ndarray | None:
        return self.policy.estimate

    def reset(self) -> None:
        self.robot.reset()
        self.policy.reset()

    def state(self) -> eval_obs.RobotState:
        return self.robot.state()

    def observe(self) -> np.ndarray:
        """This control step's policy input (call once per step: it feeds the history)."""
        return self.policy.observe(self.robot.state())

    def act(self, obs: np.ndarray) -> np.ndarray:
        """The action of the step the robot is about to take (its `step_count`, the step index)."""
        return self.policy.act(obs, self.robot.step_count)

    def true_estimates(self) -> np.ndarray:
        return self.policy.true_estimates(self.robot.state())

    def step(self, action: np.ndarray) -> None:
        self.robot.step(action)


@dataclass
class EvalSettings:
    seed: int = 0
    episodes: int = 5
    duration_s: float = 20.0
    video: bool = True
    video_fps: int = 30
    command_ranges: dict[str, list[float]] | None = None
    """Velocity command ranges {lin_vel_x, lin_vel_y, ang_vel_yaw: [lo, hi]} replacing the
    contract's; None uses the ones the policy was trained with."""
    motion: str | None = None
    """A tracker: another clip to track instead of the one embedded in the policy."""
    prompt: str | None = None
    """An FB policy: the name of the contract's prompt to run it with (its z, or a motion prompt's
    z of each step)."""
    goal_threshold: float = GOAL_THRESHOLD
    """A goal prompt counts as reached once its z-space distance ||B(s) - z|| / sqrt(d) is below this."""
    perturbation: Perturbation = field(default_factory=Perturbation)
    """What is changed about the robot (physics step, friction, payload, gains, latency)."""

    def __post_init__(self) -> None:
        """Refuse, in one line and before any work, what would crash the run or put a NaN in its
        report (no episodes: a mean over nothing)."""
        check_seed(self.seed)
        if not (is_int(self.episodes) and 1 <= self.episodes <= MAX_EPISODES):
            raise UserError(
                f"episodes is {self.episodes!r}; it must be a whole number in [1, {MAX_EPISODES}]"
            )
        check_duration(self.duration_s)
        if not (is_int(self.video_fps) and 1 <= self.video_fps <= 1000):
            raise UserError(f"video fps is {self.video_fps!r}; it must be a whole number in [1, 1000]")
        if not (is_number(self.goal_threshold) and self.goal_threshold > 0):
            raise UserError(f"goal threshold is {self.goal_threshold!r}; it must be a finite number > 0")
        for name, value in self.perturbation.as_dict().items():  # a report holds them
            if value is not None and not is_number(value):
                raise UserError(f"perturbation {name} is {value!r}; it must be a finite number")


def check_seed(seed: object) -> None:
    """A seed numpy takes: a whole number >= 0 (its SeedSequence refuses negatives)."""
    if not (is_int(seed) and seed >= 0):
        raise UserError(f"seed is {seed!r}; it must be a whole number >= 0")


def check_duration(duration_s: object, what: str = "duration") -> None:
    if not (is_number(duration_s) and 0 < duration_s <= MAX_DURATION_S):
        raise UserError(f"{what} is {duration_s!r} s; it must be a number in (0, {MAX_DURATION_S:g}] s")


REPORT, ROLLOUT, VIDEO = "report.json", "rollout.mcap", "video.mp4"
OUTPUTS = (REPORT, ROLLOUT, VIDEO)
"""The files `evaluate` writes into its folder: the only ones it ever replaces or removes there."""


def check_out_dir(out_dir: Path) -> None:
    """An output folder that is one, or can be made: a one-line UserError where it, or the nearest
    part of its path that exists, is a file."""
    existing = next(p for p in (out_dir, *out_dir.parents) if p.exists())
    if not existing.is_dir():
        raise UserError(f"output folder {out_dir}: {existing} exists and is not a folder")


def make_out_dir(out_dir: Path) -> None:
    check_out_dir(out_dir)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as err:  # e.g. no permission
        raise UserError(f"cannot create output folder {out_dir}: {err.strerror}") from None


def remove_stale_outputs(out_dir: Path, written: set[str]) -> None:
    """Remove the outputs of an earlier evaluation in `out_dir` that this one did not write (an old
    video beside a report saying there is none), and partial files a killed run left; nothing else
    in the folder is the evaluator's to touch."""
    for name in OUTPUTS:
        if name not in written:
            (out_dir / name).unlink(missing_ok=True)
        partial_path(out_dir / name).unlink(missing_ok=True)
    video_partial(out_dir / VIDEO).unlink(missing_ok=True)


def evaluate(
    policy_path: Path,
    out_dir: Path,
    model_path: str | Path | None = None,
    settings: EvalSettings | None = None,
) -> dict:
    """Run seeded episodes, write report.json + rollout.mcap (+ video.mp4), return the report.
    Without `model_path` a velocity policy runs on its training model and a tracker on the robot's
    sim2sim target (Menagerie's full-mesh G1) where its contract names one. Bad settings, contract
    or `out_dir` are refused before anything is written; a failed run leaves no partial file."""
    settings = settings or EvalSettings()
    out_dir = Path(out_dir)
    check_out_dir(out_dir)
    if model_path is None:
        contract = load_policy(Path(policy_path))[1]
        if contract.command_kind in TRACKER_KINDS and contract.target_model:
            model_path = contract_model(contract.target_model)
    sim = Sim2Sim(policy_path, model_path, perturbation=settings.perturbation)
    c = sim.contract
    kind = command_kind(c.command_kind)
    params = {**c.command_params, **(settings.command_ranges or {})}
    if settings.motion is not None:
        if c.command_kind not in TRACKER_KINDS:
            raise ContractError(f"--motion needs a tracker; this policy's command kind is '{c.command_kind}'")
        params = params_with_clip(params, settings.motion, c.joint_names)
    if c.command_kind == "prompt" or settings.prompt is not None:
        params = prompt_params(c, policy_path, settings.prompt, settings.goal_threshold)
        sim.policy.z = prompt_z(params)
    kind.validate(params)
    schedule = kind.schedule(params, c.control_dt_s, np.random.default_rng(settings.seed))
    max_steps = schedule.episode_steps(int(round(settings.duration_s / c.control_dt_s)))
    if max_steps < 1:  # an episode of no steps has no metrics (NaN means)
        raise UserError(
            f"duration {settings.duration_s} s is shorter than one control step ({c.control_dt_s} s)"
        )
    scorers = [SurvivalScorer(), kind.scorer(params), EffortScorer(), EstimateScorer()]
    make_out_dir(out_dir)
    mcap_path = out_dir / ROLLOUT
    video = None
    if settings.video and isinstance(schedule, MotionSchedule):  # the robot beside its reference
        ghost = lambda: schedule.reference_qpos(sim.robot)  # noqa: E731
        video = VideoRecorder(sim.robot, out_dir / VIDEO, 30, 640, 480, ghost=ghost)
    elif settings.video:
        markers = map_attention_markers(sim.policy, sim.robot)  # where an attention policy looks
        video = VideoRecorder(sim.robot, out_dir / VIDEO, settings.video_fps, 640, 480, markers=markers)
    with aborted_on_error(video), atomic_output(mcap_path) as tmp, McapLog(tmp) as log:
        episodes = rollout(
            sim.policy,
            sim.robot,
            schedule,
            scorers,
            episodes=settings.episodes,
            seed=settings.seed,
            max_steps=max_steps,
            log=log,
            video=video,
        )
    video_path = video.finish() if video is not None else None
    remove_stale_outputs(out_dir, {REPORT, ROLLOUT, VIDEO} if video_path else {REPORT, ROLLOUT})
    report = {
        "policy": report_name(policy_path, out_dir),
        "model": report_name(sim.robot.model_name, out_dir),
        "seed": settings.seed,
        "episodes": settings.episodes,
        "duration_s": settings.duration_s,
        "command_ranges": settings.command_ranges,
        "perturbation": settings.perturbation.as_dict(),
        **({"motion": report_name(settings.motion, out_dir)} if settings.motion else {}),
        **({"prompt": settings.prompt, "prompt_kind": params["prompt"]["kind"]} if settings.prompt else {}),
        **summarise(scorers, episodes),
        "per_episode": [e.metrics for e in episodes],
        "rollout_mcap": report_name(mcap_path, out_dir),
        "video": report_name(video_path, out_dir) if video_path else None,
        "video_note": video.note if video is not None else "disabled",
    }
    write_report(report, out_dir)
    return report


def write_report(report: dict, out_dir: Path, name: str = REPORT) -> None:
    """A JSON report, written atomically as strict JSON: a NaN or infinity raises ValueError and
    writes nothing (the inputs that would make one are refused before the run)."""
    atomic_write_json(out_dir / name, report)


def report_name(path: str | Path, out_dir: Path) -> str:
    """How a report names a file: relative to the repository root when inside it, else relative to
    the report's folder; a `pkg://` name as it is. (Absolute paths tie a committed report to the
    machine that wrote it.)"""
    if str(path).startswith(PACKAGE_SCHEME):
        return str(path)
    resolved = Path(path).resolve()
    if resolved.is_relative_to(REPO_ROOT):
        return resolved.relative_to(REPO_ROOT).as_posix()
    return Path(os.path.relpath(resolved, Path(out_dir).resolve())).as_posix()


__all__ = [
    "Sim2Sim",
    "EvalSettings",
    "evaluate",
    "load_policy",
    "write_report",
    "report_name",
    "Perturbation",
    "estimate_errors",
    "ModelError",
    "ContractError",
]
