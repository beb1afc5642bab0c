"""Zero-shot prompts of a trained FB run (`legged-rl prompt`), and their returns in the training env.

- A reward prompt is z = normalise(sum_i r(s'_i) B(s'_i)) over next states s' from the run's saved
  replay buffer (else from a fresh rollout of the trained actor with random z's).
- A goal prompt is z = B(g) of one buffer state (goal=INDEX) or of a motion clip's frame
  (goal=CLIP@SECONDS, encoded by the env as FB-CPR's expert clips are).
- A motion (tracking) prompt is one z per control step of a clip: z_t = normalise(mean of B over the
  clip's next `algo.cpr.expert_window` frames), as FB-CPR's expert z's are formed.

Each is written to RUN/prompts/<name>.json, then scored in a fresh training env against random
z's: a reward prompt by the prompt's mean per-step reward over full episodes (a fallen robot scores 0
for the rest of its episode, as `Episode_Prompt/*` counts it), a goal prompt by its distance to the
goal in B's normalised input space (`goal_feature_rmse`), a motion prompt by its joint-position RMSE
to the clip."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import torch

from legged_rl.algorithms import get_algorithm
from legged_rl.algos.fb.agent import FBAgent, RolloutZ
from legged_rl.algos.fb.replay import ReplayBuffer
from legged_rl.algos.fb.runner import BUFFER_FILE, POLICY_GROUP, build_agent, true_next_states
from legged_rl.atomic import atomic_write_text
from legged_rl.checkpoint import load_checkpoint
from legged_rl.config import TrainConfig, without_clip_starts
from legged_rl.envs.legged_env import LeggedEnv
from legged_rl.errors import UserError, one_line
from legged_rl.train import latest_checkpoint, load_run_config, make_env

PROMPTS_DIR = "prompts"
DEFAULT_SAMPLES = 100_000
RANDOM_Z = 8
"""Random z's each prompt is compared with."""
COLLECT_ENVS = 64
"""Parallel envs of a rollout that collects samples for a run without a saved buffer."""


@dataclasses.dataclass
class FBRun:
    """A trained FB agent with the config it was trained with; `env` (one env) computes prompt rewards."""

    cfg: TrainConfig
    agent: FBAgent
    env: LeggedEnv
    run_dir: Path | None = None
    checkpoint: Path | None = None
    iterations_done: int = 0


def check_fb_run(run_dir: Path) -> TrainConfig:
    """The run's config; a UserError for a folder that is no run or no FB run."""
    cfg = load_run_config(run_dir)
    if cfg.algo.name != "fb":
        raise UserError(f"{run_dir} is not an FB run (algo={cfg.algo.name}); prompts need algo=fb")
    return cfg


def load_run(run_dir: Path) -> FBRun:
    """An FB run's latest checkpoint, loaded into an agent."""
    cfg = check_fb_run(run_dir)
    checkpoint = latest_checkpoint(run_dir)
    loaded = load_checkpoint(checkpoint)
    get_algorithm("fb").check_checkpoint(loaded, checkpoint)
    env = make_env(cfg, num_envs=1)
    agent = build_agent(cfg.algo, env, cfg.seed)
    try:
        agent.load_state_dict(loaded["agent"])
    except Exception as err:
        raise UserError(f"checkpoint {checkpoint} does not fit the run's config: {one_line(err)}") from err
    return FBRun(cfg, agent, env, run_dir, checkpoint, int(loaded["iterations_done"]))


# ----- samples -----
def saved_goals(run: FBRun) -> torch.Tensor | None:
    """The next-state goal rows of the run's saved buffer, oldest first; None without one."""
    path = run.run_dir / BUFFER_FILE if run.run_dir is not None else None
    if path is None or not path.is_file():
        return None
    return ReplayBuffer.from_file(path).chronological()["next_goal"]


@torch.no_grad()
def collect_goals(run: FBRun, count: int, seed: int) -> torch.Tensor:
    """(count, goal_dim) next-state goal rows of a fresh env rolled out by the trained actor, with
    exploration noise and random z's (renewed as in training): the training distribution, roughly."""
    env = make_env(dataclasses.replace(run.cfg, seed=seed), num_envs=COLLECT_ENVS)
    generator = torch.Generator().manual_seed(seed)
    z = RolloutZ(run.agent, env.num_envs, generator)
    policy, rows = env.get_observations()[POLICY_GROUP], []
    for _ in range(math.ceil(count / env.num_envs)):
        action = run.agent.act(policy, z.z, explore=True, generator=generator)
        obs, _, done, extras = env.step(action * run.cfg.algo.action_bound)
        rows.append(true_next_states(obs, extras)[1])
        z.step(done.bool())
        policy = obs[POLICY_GROUP]
    return torch.cat(rows)[:count]


def prompt_goals(
    run: FBRun, samples: int | None, seed: int, needed: int | None = None
) -> tuple[torch.Tensor, str]:
    """(goal rows, where they came from): the saved buffer, else a collection of `needed` (default
    `samples`) rows, announced in one line."""
    goals = saved_goals(run)
    if goals is not None:
        return goals, "buffer"
    count = needed if needed is not None else samples or DEFAULT_SAMPLES
    print(f"no saved replay buffer in {run.run_dir}: collecting {count} transitions with the trained actor")
    return collect_goals(run, count, seed), "collected"


# ----- prompts -----
def reward_prompt(run: FBRun, name: str, goals: torch.Tensor) -> torch.Tensor:
    """z of the configured prompt `name` over next-state goal rows (N, goal_dim), (d,)."""
    rewards = torch.as_tensor(run.env.prompt_reward_of(name, goals), dtype=torch.float32)
    if not float(rewards.sum()) > 0.0:
        raise UserError(f"prompt '{name}' rewards none of the {len(goals)} samples; no z can be formed")
    return run.agent.reward_prompt(goals, rewards)


def subsample(goals: torch.Tensor, samples: int | None, seed: int) -> torch.Tensor:
    """At most `samples` rows (default DEFAULT_SAMPLES), drawn without repeats, seeded."""
    n = min(samples or DEFAULT_SAMPLES, len(goals))
    if n == len(goals):
        return goals
    return goals[torch.randperm(len(goals), generator=torch.Generator().manual_seed(seed))[:n]]


# ----- returns in the env -----
def random_z(agent: FBAgent, count: int, seed: int) -> torch.Tensor:
    """(count, d) z's uniform on the sphere of radius sqrt(d), seeded."""
    return agent.sample_z(count, generator=torch.Generator().manual_seed(seed))


@torch.no_grad()
def episode_scores(cfg: TrainConfig, act, episodes: int, seed: int, score) -> torch.Tensor:
    """`act(policy_obs, t) -> env actions` (noise-free) at step t in a fresh env of `episodes` envs
    (seeded: every policy meets the same starts), one full episode each; `score(env, next_goal, t)`
    gives each env's value of step t. Returns (episodes, steps) values, NaN after an env's episode ended.
    A prompted FB actor and a per-prompt PPO baseline are scored by this same loop, from the
    default pose (whatever share of training episodes started on clips)."""
    env = make_env(dataclasses.replace(without_clip_starts(cfg), seed=seed), num_envs=episodes)
    policy = env.get_observations()[POLICY_GROUP]
    running = torch.ones(episodes, dtype=torch.bool)
    values = torch.full((episodes, env.max_episode_length), math.nan, dtype=torch.float64)
    for t in range(env.max_episode_length):
        obs, _, done, extras = env.step(act(policy, t))
        step = score(env, true_next_states(obs, extras)[1], t).double()
        values[:, t] = torch.where(running, step, math.nan)
        running &= ~done.bool()
        if not running.any():
            break
        policy = obs[POLICY_GROUP]
    return values


def mean_step_reward(values: torch.Tensor) -> float:
    """The mean per-step reward over full episodes (steps after a fall count as 0)."""
    return float(values.nan_to_num(0.0).sum(1).div(values.shape[1]).mean())


def _fb_scores(run: FBRun, z: torch.Tensor, episodes: int, seed: int, score) -> torch.Tensor:
    """`episode_scores` of the actor under one z (d,), or z row t at step t of a schedule (T, d)
    (its last row after T steps)."""
    bound = run.cfg.algo.action_bound

    def act(policy: torch.Tensor, t: int) -> torch.Tensor:
        return run.agent.act(policy, z if z.dim() == 1 else z[min(t, len(z) - 1)]) * bound

    return episode_scores(run.cfg, act, episodes, seed, score)


def prompt_return(
    run: FBRun | Path | str, z: torch.Tensor, prompt: str, episodes: int = 16, seed: int = 0
) -> float:
    """The mean per-step reward of the configured prompt `prompt` under z (d,) over `episodes`
    full episodes in a fresh, seeded training env: the episode's reward sum over its full length."""
    run = run if isinstance(run, FBRun) else load_run(Path(run))
    return mean_step_reward(
        _fb_scores(run, z, episodes, seed, lambda env, _goal, _t: env.prompt_reward(prompt))
    )


def goal_feature_rmse(
    run: FBRun, z: torch.Tensor, goal: torch.Tensor, episodes: int = 16, seed: int = 0
) -> float:
    """How far the states reached under z are from `goal` (goal_dim,) in B's input: the RMS over
    features of the difference of their normalised backward features (B's own input normalisation),
    averaged over the steps of `episodes` full episodes. Not the evaluator's `goal_z_distance_*`,
    which compares B's output with z (`eval/prompt.py`)."""
    norm = run.agent.goal_normalizer
    target = norm(goal)

    def distance(env, next_goal, _t):
        return (norm(next_goal) - target).pow(2).mean(-1).sqrt()

    values = _fb_scores(run, z, episodes, seed, distance)
    return float(values.nanmean(1).mean())


def motion_error(
    run: FBRun, z: torch.Tensor, joint_pos: torch.Tensor, episodes: int = 16, seed: int = 0
) -> float:
    """Mean joint-position RMSE (rad) to a clip's reference joint_pos (T, J) under the tracking z's
    z (T, d) (or one z (d,) for every step), over the clip's steps while each robot is up: z_t acts
    at step t, whose state is compared with frame t + 1. Episodes start in the default pose."""
    steps = len(joint_pos) - 1

    def error(env, _goal, t):
        if t >= steps:
            return torch.full((env.num_envs,), math.nan, dtype=torch.float64)
        return (env.joint_pos - joint_pos[t + 1]).pow(2).mean(-1).sqrt()

    values = _fb_scores(run, z, episodes, seed, error)
    return float(values.nanmean(1).nanmean())


# ----- `legged-rl prompt` -----
def parse_spec(spec: str) -> tuple[str, str]:
    """(kind, value) of a `reward=NAME | goal=INDEX | goal=CLIP@SECONDS | motion=CLIP` argument."""
    kind, sep, value = spec.partition("=")
    if not sep or kind not in ("reward", "goal", "motion") or not value:
        raise UserError(
            f"bad prompt '{spec}': expected reward=NAME, goal=INDEX, goal=CLIP@SECONDS or motion=CLIP"
        )
    if kind == "goal" and not value.isdigit():
        clip, at, seconds = value.rpartition("@")
        if not at or not clip or not _is_time(seconds):
            raise UserError(
                f"bad prompt '{spec}': goal= takes a buffer row index (0, 1, ...) or CLIP@SECONDS"
                " (a pose of a motion clip, e.g. g1/g1_moves/bonus/B_HandsUp.csv@3.5)"
            )
    return kind, value


def _is_time(text: str) -> bool:
    try:
        return math.isfinite(float(text)) and float(text) >= 0.0
    except ValueError:
        return False


def clip_prompt_source(run: FBRun, clip: str) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """A clip's backward rows and reference in the run's env (a UserError for a task without clips)."""
    if not hasattr(run.env, "clip_reference"):
        raise UserError(f"task {run.cfg.task.name} cannot read motion clips for goal or motion prompts")
    return run.env.clip_reference(clip)


def motion_prompt(agent: FBAgent, rows: torch.Tensor, window: int) -> torch.Tensor:
    """(T, d) tracking z's of a clip's backward rows (T, goal_dim): z_t = normalise(mean of B over the
    `window` frames after t), the last frame repeated past the clip's end."""
    steps = torch.arange(len(rows)).unsqueeze(1) + 1 + torch.arange(window)
    return agent.expert_z(rows[steps.clamp(max=len(rows) - 1)])


def make_prompt(
    run_dir: Path,
    spec: str,
    samples: int | None = None,
    episodes: int = 16,
    seed: int = 0,
    evaluate: bool = True,
) -> Path:
    """Write RUN/prompts/<name>.json for `spec` (and, with `evaluate`, its score against random z's);
    returns the path. Bad input is a UserError, raised before any heavy work."""
    kind, value = parse_spec(spec)
    if (samples is not None and samples < 1) or episodes < 1:
        raise UserError("--samples and --episodes must be positive")
    cfg = check_fb_run(run_dir)
    if kind == "reward" and value not in cfg.task.prompts:
        raise UserError(f"unknown prompt '{value}' (known: {sorted(cfg.task.prompts)})")
    run = load_run(run_dir)
    source = {"run": str(run_dir), "checkpoint": run.checkpoint.name, "iterations_done": run.iterations_done}
    if kind == "reward":
        goals, origin = prompt_goals(run, samples, seed)
        goals = subsample(goals, samples, seed)
        z = reward_prompt(run, value, goals)
        prompt = cfg.task.prompts[value]
        source |= {"samples": len(goals), "samples_from": origin, "seed": seed}
        source["reward"] = {"function": prompt.reward, "params": dict(prompt.params)}
        name = value
    elif kind == "goal" and value.isdigit():
        index = int(value)
        goals, origin = prompt_goals(run, samples, seed, needed=index + 1)
        if index >= len(goals):
            raise UserError(f"goal={index}: the {origin} samples hold only {len(goals)} states")
        goal = goals[index]
        z = run.agent.goal_prompt(goal)
        source |= {"index": index, "samples_from": origin, "goal": goal.tolist()}
        name = f"goal_{index}"
    elif kind == "goal":
        clip, _, seconds = value.rpartition("@")
        rows, _ = clip_prompt_source(run, clip)
        frame = round(float(seconds) / run.env.control_dt_s)
        if frame >= len(rows):
            raise UserError(f"goal={value}: the clip lasts {(len(rows) - 1) * run.env.control_dt_s:.2f} s")
        goal = rows[frame]
        z = run.agent.goal_prompt(goal)
        source |= {"clip": clip, "time_s": float(seconds), "frame": frame, "goal": goal.tolist()}
        name = f"goal_{Path(clip).stem}_{float(seconds):g}s".replace(".", "_")
    else:
        rows, reference = clip_prompt_source(run, value)
        window = run.cfg.algo.cpr.expert_window
        z = motion_prompt(run.agent, rows, window)
        source |= {"clip": value, "frames": len(rows), "window": window}
        name = f"motion_{Path(value).stem}"
    record = {"name": name, "kind": kind, "z": z.tolist(), "source": source}
    if kind == "motion":
        fps = 1.0 / run.env.control_dt_s
        record["reference"] = {"fps": fps, **{k: v.tolist() for k, v in reference.items()}}
    path = run_dir / PROMPTS_DIR / f"{name}.json"
    write_record(path, record)
    print(f"prompt {name} ({kind}, z of {z.shape[-1]}): {path}")
    if evaluate:
        record["eval"] = evaluate_prompt(run, record, goal if kind == "goal" else None, episodes, seed)
        write_record(path, record)
    return path


def evaluate_prompt(run: FBRun, record: dict, goal: torch.Tensor | None, episodes: int, seed: int) -> dict:
    """The prompt's z and RANDOM_Z random z's scored alike; prints both."""
    z = torch.tensor(record["z"])
    randoms = random_z(run.agent, RANDOM_Z, seed)
    if record["kind"] == "motion":
        metric = "joint_pos_rmse"
        reference = torch.tensor(record["reference"]["joint_pos"], dtype=torch.float64)

        def score(zi):
            return motion_error(run, zi, reference, episodes, seed)
    elif goal is None:
        metric = "mean_step_reward"

        def score(zi):
            return prompt_return(run, zi, record["name"], episodes, seed)
    else:
        metric = "goal_feature_rmse"

        def score(zi):
            return goal_feature_rmse(run, zi, goal, episodes, seed)

    prompted, random_scores = score(z), [score(zi) for zi in randoms]
    random_mean = sum(random_scores) / len(random_scores)
    better = "higher" if metric == "mean_step_reward" else "lower"
    print(
        f"{metric} ({better} is better; {episodes} episodes, seed {seed}): "
        f"prompt {prompted:.4f}, {RANDOM_Z} random z's {random_mean:.4f}"
    )
    return {
        "metric": metric,
        "episodes": episodes,
        "seed": seed,
        "prompt": prompted,
        "random_z": random_scores,
        "random_z_mean": random_mean,
    }


def write_record(path: Path, record: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, json.dumps(record, indent=1) + "\n")
