"""The `prompt` command kind in the evaluator: an FB policy pi(obs, z) run with the z of one of its
prompts (its contract part, the checks of `backward` and `prompts`: `legged_rl/contract/prompt.py`).

An FB export (`legged_rl/export/fb_export.py`) carries its prompts in the contract (`prompts`: each
a z, for a reward prompt its reward function and parameters, for a motion prompt one z per control
step and the clip they encode) and its backward map B as a second ONNX file (`backward`: the file
and its observation terms). `eval POLICY --prompt NAME` picks one; the schedule gives no command
(the policy's second input is the prompt's z: fixed, or a motion prompt's row of each step, the last
row held), and the scorer scores the state each control step reached:

- a reward prompt by its own reward (the function of `legged_rl/terms/prompts.py` the env trains PPO
  baselines on, fed the backward group's raw features as the env computes them): the mean per
  step, and the return, the sum of reward x control dt over the episode (0 on an exploded step, as
  in the env);
- a goal prompt by its z-space distance `goal_z_distance_*`: ||B(s) - z|| / sqrt(d) with z =
  B(goal) (B and z have norm sqrt(d): 0 at the goal's features, sqrt(2) orthogonal, 2 opposite),
  and the first time it is within `goal_threshold` (`legged-rl prompt` scores a goal prompt in
  the training env in B's input space instead: `algos/fb/prompting.py:goal_feature_rmse`);
- a motion prompt by its tracking errors against the clip (`eval/prompt_motion.py`); its episodes
  last the evaluator's duration or the clip's T control steps, whichever is shorter.

The contract's `command.params` are {}; `prompt_params` fills in the chosen prompt for the schedule
and the scorer. numpy + onnxruntime.
"""

from __future__ import annotations

import math
from pathlib import Path
from types import SimpleNamespace
from typing import TYPE_CHECKING

import numpy as np
import onnxruntime as ort

from legged_rl.contract.rules import ContractError
from legged_rl.errors import UserError
from legged_rl.eval import observations as eval_obs
from legged_rl.eval.prompt_motion import MotionPromptErrors
from legged_rl.eval.schedules import CommandSchedule
from legged_rl.eval.scorers import Scorer
from legged_rl.terms.prompts import resolve_prompt

if TYPE_CHECKING:
    from legged_rl.contract.schema import Contract
    from legged_rl.eval.episode import Episode
    from legged_rl.eval.robot import Robot

GOAL_THRESHOLD = 0.5
"""Default z-space distance / sqrt(d) under which a goal counts as reached (cosine above 0.875)."""


def prompt_params(contract: Contract, policy_path: Path, name: str | None, goal_threshold: float) -> dict:
    """The schedule's and scorer's params for the prompt `name`; a one-line ContractError where the
    policy is not a prompt policy, no prompt or an unknown one is named."""
    if contract.command_kind != "prompt":
        raise ContractError(
            f"--prompt needs an FB policy; this policy's command kind is '{contract.command_kind}'"
        )
    known = ", ".join(sorted(contract.prompts)) or "none"
    if name is None:
        raise ContractError(
            f"this FB policy is run with one of its prompts: --prompt NAME (its prompts: {known})"
        )
    if name not in contract.prompts:
        raise ContractError(f"unknown prompt '{name}' (this policy's prompts: {known})")
    backward_path = Path(policy_path).parent / contract.backward["file"]
    return {
        "name": name,
        "prompt": contract.prompts[name],
        "backward": contract.backward,
        "backward_path": str(backward_path),
        "goal_threshold": float(goal_threshold),
    }


def prompt_z(params: dict) -> np.ndarray:
    """The chosen prompt's z's as the policy feeds them, (T, d) float32: row min(t, T - 1) at control
    step t (a reward or goal prompt: one row, its fixed z)."""
    return np.atleast_2d(np.asarray(params["prompt"]["z"], dtype=np.float32))


def backward_features(terms: list[dict], state: eval_obs.RobotState) -> dict[str, np.ndarray]:
    """{term: raw value} of B's input: the float32 group as the env builds it, each term divided by
    its scale in float64 (the env's `FBTask.backward_features`; a clipped value stays clipped)."""
    obs = eval_obs.build_observation(terms, state).astype(np.float64)
    features, start = {}, 0
    for term in terms:
        features[term["name"]] = obs[start : start + term["size"]] / term["scale"]
        start += term["size"]
    return features


def reward_function(name: str, reward: dict, feature_names: list[str]):
    """A reward prompt's function bound to its parameters: features -> reward in [0, 1]."""
    # The prompt rewards are shared array code (legged_rl/terms/prompts.py, numpy and torch): the
    # evaluator scores a prompt with the very function the env trains a PPO baseline on.
    config = SimpleNamespace(reward=reward["function"], params=reward["params"])
    try:
        return resolve_prompt(name, {name: config}, feature_names)
    except UserError as err:
        raise ContractError(str(err)) from None


def load_backward(path: Path, terms: list[dict], z_dim: int) -> ort.InferenceSession:
    """B's ONNX session (one thread, as the policy's), checked against the contract's terms and z."""
    if not path.is_file():
        raise ContractError(f"the policy's backward map {path} is missing (the contract's 'backward.file')")
    options = ort.SessionOptions()
    options.intra_op_num_threads = options.inter_op_num_threads = 1
    try:
        session = ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])
    except Exception as err:
        raise ContractError(f"{path} is not a loadable ONNX model: {str(err).splitlines()[0]}") from err
    width = sum(int(t["size"]) for t in terms)
    in_dim, out_dim = session.get_inputs()[0].shape[-1], session.get_outputs()[0].shape[-1]
    if in_dim != width or out_dim != z_dim:
        raise ContractError(
            f"{path} maps {in_dim} features to {out_dim}; the contract's backward terms have {width}"
            f" and its z's {z_dim}"
        )
    return session


class PromptSchedule(CommandSchedule):
    """No command: the policy's z is the prompt's (the policy feeds a motion prompt's row of each step)."""

    def __init__(self, params: dict, control_dt_s: float, rng: np.random.Generator) -> None:
        self.name, self.rng = params.get("name", ""), rng
        prompt = params.get("prompt", {})
        self.num_steps = len(prompt["z"]) if prompt.get("kind") == "motion" else None
        """A motion prompt's T control steps (None: a fixed z, no length of its own)."""

    def episode_steps(self, duration_steps: int) -> int:
        """A motion prompt's episode ends with its clip if that is shorter than the duration."""
        return duration_steps if self.num_steps is None else min(duration_steps, self.num_steps)

    def command(self, step: int, robot: Robot) -> np.ndarray:
        return np.zeros(0)

    def log_fields(self, command: np.ndarray, step: int) -> dict:
        if self.num_steps is None:
            return {"prompt": self.name}
        return {"prompt": self.name, "z_row": min(step, self.num_steps - 1)}


class PromptScorer(Scorer):
    """A reward prompt's own reward, a goal prompt's distance to its goal, or a motion prompt's
    tracking errors (module docstring)."""

    def __init__(self, params: dict) -> None:
        if "prompt" not in params:
            raise ContractError("a prompt policy is scored on one of its prompts: choose one (--prompt NAME)")
        prompt, self.terms = params["prompt"], params["backward"]["observation"]
        self.kind, self.z = prompt["kind"], np.asarray(prompt["z"], dtype=np.float64)
        self.threshold = params["goal_threshold"]
        if self.kind == "reward":
            names = [t["name"] for t in self.terms]
            self.reward = reward_function(params["name"], prompt["reward"], names)
        elif self.kind == "motion":
            self.tracking = MotionPromptErrors(prompt["reference"])
        else:
            self.backward_path = Path(params["backward_path"])
            self.backward = load_backward(self.backward_path, self.terms, len(self.z))
            self.input_name = self.backward.get_inputs()[0].name
        self.values: list[float] = []
        """This episode's per-step reward (reward prompt) or z-space distance to the goal (goal prompt)."""

    def reset(self, robot: Robot) -> None:
        self.values = []
        if self.kind == "motion":
            self.tracking.reset(robot)

    def after_step(self, robot: Robot, step: int) -> None:
        if self.kind == "motion":
            self.tracking.after_step(robot, step)
            return
        state = robot.state()
        if self.kind == "reward":
            self.values.append(
                0.0 if robot.exploded else float(self.reward(backward_features(self.terms, state)))
            )
        else:
            obs = eval_obs.build_observation(self.terms, state)
            b = self.backward.run(None, {self.input_name: obs[None]})[0][0].astype(np.float64)
            if not np.isfinite(b).all():  # a NaN distance would reach the report
                raise ContractError(f"the backward map {self.backward_path} output a non-finite z")
            self.values.append(float(np.linalg.norm(b - self.z) / math.sqrt(len(self.z))))

    def score(self, episode: Episode) -> dict:
        if self.kind == "motion":
            return self.tracking.score(episode)
        v = np.array(self.values)
        if self.kind == "reward":
            return {
                "prompt_reward_mean": float(np.mean(v)),
                "prompt_return": float(np.mean(v) * episode.survival_time_s),  # sum of r x dt
            }
        reached = np.flatnonzero(v < self.threshold)
        dt = episode.survival_time_s / max(episode.steps, 1)
        return {
            "goal_z_distance_final": float(v[-1]),
            "goal_z_distance_min": float(v.min()),
            "goal_z_distance_mean": float(v.mean()),
            "goal_reached": bool(reached.size),
            "time_to_goal_s": float((reached[0] + 1) * dt) if reached.size else None,
        }

    def summarise(self, episodes: list[dict]) -> dict:
        if not episodes or self.kind != "goal":
            return super().summarise(episodes)
        times = [e["time_to_goal_s"] for e in episodes if e["goal_reached"]]
        return {
            **{
                k: float(np.mean([e[k] for e in episodes]))
                for k in episodes[0]
                if k.startswith("goal_z_distance")
            },
            "goal_reached": int(len(times)),
            "time_to_goal_s": float(np.mean(times)) if times else None,
            "goal_threshold": self.threshold,
        }
