"""FB's off-policy runner: collect reward-free transitions into a replay buffer, update the agent at a
fixed ratio of gradient updates to env steps, log and checkpoint like the PPO runs.

One iteration: every env takes `num_steps_per_env` steps (uniformly random actions during the seeded
warm-up, then the actor's exploring actions for each env's rollout z), each stored with the true next
state (the env's final observation where an episode ended); then `num_updates` updates per
`update_every_steps` transitions collected since the warm-up ended, the remainder carried over.

A checkpoint `model_<N>.pt` holds N iterations: the agent, the runner's generator, the rollout z's,
the env state and the counters; with `save_buffer` the buffer goes to `buffer.pt` beside it.
"""

from __future__ import annotations

import dataclasses
import time
from collections import defaultdict
from pathlib import Path

import numpy as np
import torch

from legged_rl import algorithms, distributed
from legged_rl.algos.fb.agent import FBAgent, RolloutZ
from legged_rl.algos.fb.config import FBAlgoConfig
from legged_rl.algos.fb.replay import ReplayBuffer
from legged_rl.checkpoint import atomic_torch_save, load_checkpoint, remove_partial_writes, saved_env_state
from legged_rl.config import TrainConfig
from legged_rl.envs.legged_env import LeggedEnv
from legged_rl.errors import UserError, one_line
from legged_rl.logging.progress import ProgressBar
from legged_rl.logging.rsl_writer import McapLogWriter

POLICY_GROUP = "policy"
"""What the actor and F read."""
GOAL_GROUP = "backward"
"""What B reads (an FB task's `backward` group: tasks.fb.fb_task.BACKWARD_GROUP)."""
BUFFER_FILE = "buffer.pt"
GOAL_POOL = 1024
"""Buffer states drawn per iteration as the goals that rollout z's are renewed from."""
EXPERT_POOL = 256
"""Expert windows drawn per iteration that FB-CPR's rollout z's are renewed from."""


def build_runner(cfg: TrainConfig, env: LeggedEnv, run_dir: Path, progress: bool) -> FBRunner:
    """The registry's `build_runner` for algo=fb."""
    return FBRunner(cfg, env, Path(run_dir), progress)


def build_agent(algo: FBAlgoConfig, env: LeggedEnv, seed: int, device: str = "cpu") -> FBAgent:
    """An agent sized to the env: actor and F on its policy group, B on its backward group."""
    obs = env.get_observations()
    if GOAL_GROUP not in obs:
        raise UserError(f"algo=fb needs an FB task (one with a '{GOAL_GROUP}' observation group)")
    dims = obs[POLICY_GROUP].shape[1], env.num_actions, obs[GOAL_GROUP].shape[1]
    return FBAgent(algo, *dims[:2], goal_dim=dims[2], device=device, seed=seed)


def true_next_states(obs, extras: dict) -> tuple[torch.Tensor, torch.Tensor]:
    """(policy rows, goal rows) of the states a step reached: for envs whose episode ended, their
    final observation, not the reset observation `obs` holds."""
    policy, goal = obs[POLICY_GROUP].clone(), obs[GOAL_GROUP].clone()
    if "final_observation" in extras:
        ids, final = extras["final_observation_ids"], extras["final_observation"]
        policy[ids], goal[ids] = final[POLICY_GROUP], final[GOAL_GROUP]
    return policy, goal


class FBRunner:
    """A `legged_rl.algorithms.TrainingRunner` for FB and FB-CPR (`algo.cpr.enabled`: the env's
    `expert_motions` give the expert windows). The agent lives on `cfg.device`; env, buffer and
    expert rows stay in CPU memory."""

    def __init__(self, cfg: TrainConfig, env: LeggedEnv, run_dir: Path, progress: bool = True) -> None:
        self.cfg, self.algo, self.env, self.run_dir, self.progress = cfg, cfg.algo, env, run_dir, progress
        if distributed.from_env().enabled:
            raise UserError("algo=fb trains in one process; run it without torchrun")
        self.agent = build_agent(self.algo, env, cfg.seed, cfg.device)
        self.expert = None
        if self.algo.cpr.enabled:
            if not hasattr(env, "expert_motions"):
                raise UserError("algo.cpr.enabled needs an FB task with expert motions (task.expert_clips)")
            self.expert = env.expert_motions(self.algo.cpr.expert_window)
            print(f"FB-CPR expert set: {len(self.expert.names)} clips, {self.expert.num_frames} frames")
        self.buffer = ReplayBuffer(
            self.algo.buffer_capacity,
            self.agent.obs_dim,
            self.agent.act_dim,
            goal_dim=self.agent.goal_dim,
            rewards=self.agent.aux,
        )
        # Warm-up actions, batches and expert windows: a stream apart from the agent's.
        self.generator = torch.Generator().manual_seed(cfg.seed + 1_000_003)
        # Exploration noise and rollout z's are drawn where the agent lives (the same stream on CPU).
        self.agent_generator = self.generator
        if self.agent.device.type != "cpu":
            self.agent_generator = torch.Generator(self.agent.device).manual_seed(cfg.seed + 2_000_003)
        self.rollout_z = RolloutZ(self.agent, env.num_envs, self.agent_generator)
        self.obs = env.get_observations()
        self.current_learning_iteration = 0
        self.transitions = 0
        """Env steps collected, summed over envs."""
        self.warmup_end = self.algo.warmup_steps
        """Transition count at which the warm-up ends (a resume without a saved buffer moves it)."""
        self.update_credit = 0
        """Updates owed times update_every_steps: exact integer carry of the fractional remainder."""
        remove_partial_writes(run_dir, (BUFFER_FILE,))  # a killed run's unfinished buffer write

    # ----- training -----
    def learn(self, num_learning_iterations: int) -> None:
        start = self.current_learning_iteration
        end = start + num_learning_iterations
        writer = McapLogWriter(self.run_dir)
        writer.store_config(self.cfg, dataclasses.asdict(self.algo))
        bar = ProgressBar(end, start=start) if self.progress else None
        try:
            for it in range(start, end):
                stats = self.iteration()
                self.current_learning_iteration = it + 1
                self._log(writer, it, stats)
                if bar is not None:
                    bar.update(it, stats["Perf/total_fps"], None)
                if (it + 1) % self.algo.save_interval == 0 or it + 1 == end:
                    self.save(self.run_dir / f"model_{it + 1}.pt", writer)
        finally:
            if bar is not None:
                bar.close()
            writer.stop()

    def iteration(self) -> dict[str, float]:
        """Collect one iteration's transitions, then run the updates they are owed; returns its stats."""
        t0 = time.perf_counter()
        before = self.transitions
        episode_logs = self._collect()
        t1 = time.perf_counter()
        losses = [
            self.agent.update(self.buffer.sample(self.algo.batch_size, self.generator), self._expert_batch())
            for _ in range(self._updates_owed(before))
        ]
        t2 = time.perf_counter()
        stats = {f"Loss/{k}": float(np.mean([m[k] for m in losses])) for k in (losses[0] if losses else {})}
        stats |= {k: float(np.mean(v)) for k, v in episode_logs.items()}
        stats |= {
            "Perf/total_fps": (self.transitions - before) / max(t2 - t0, 1e-9),
            "Perf/collection_time": t1 - t0,
            "Perf/learning_time": t2 - t1,
            "Train/buffer_size": float(len(self.buffer)),
            "Train/env_steps": float(self.transitions),
            "Train/updates": float(len(losses)),
            "Train/total_updates": float(self.agent.num_updates),
        }
        return stats

    def _collect(self) -> dict[str, list[float]]:
        """`num_steps_per_env` steps of every env into the buffer; returns the episode logs seen."""
        env, bound = self.env, self.algo.action_bound
        logs: dict[str, list[float]] = defaultdict(list)
        goals = self._goal_pool()
        expert = self.expert.windows(EXPERT_POOL, self.generator) if self.expert is not None else None
        policy = self.obs[POLICY_GROUP]
        for _ in range(self.algo.num_steps_per_env):
            action = self._actions(policy)
            obs, reward, done, extras = env.step(action * bound)
            next_policy, next_goal = true_next_states(obs, extras)
            ended = done.bool()
            terminated = ended & ~extras["time_outs"].bool()  # a timeout is no termination
            aux_reward = reward if self.agent.aux else None
            self.buffer.add(policy, action, next_policy, terminated, next_goal=next_goal, reward=aux_reward)
            self.transitions += env.num_envs
            self.rollout_z.step(ended, goal_obs=goals, expert_windows=expert)
            for key, value in extras["log"].items():
                logs[key].append(float(value))
            self.obs, policy = obs, obs[POLICY_GROUP]
        return logs

    def _actions(self, policy: torch.Tensor) -> torch.Tensor:
        """(num_envs, act_dim) in [-1, 1]: uniform during the warm-up, then the exploring actor."""
        if self.transitions < self.warmup_end:
            shape = (self.env.num_envs, self.agent.act_dim)
            return torch.rand(shape, generator=self.generator) * 2.0 - 1.0
        action = self.agent.act(policy, self.rollout_z.z, explore=True, generator=self.agent_generator)
        return action.cpu()

    def _expert_batch(self) -> dict[str, torch.Tensor] | None:
        if self.expert is None:
            return None
        return {"obs": self.expert.windows(self.algo.cpr.expert_batch_windows, self.generator)}

    def _goal_pool(self) -> torch.Tensor | None:
        if len(self.buffer) == 0:
            return None
        return self.buffer.sample(GOAL_POOL, self.generator)["next_goal"]

    def _updates_owed(self, before: int) -> int:
        """Updates for the transitions collected since `before`, counting only those past the warm-up."""
        eligible = max(0, self.transitions - max(before, self.warmup_end))
        self.update_credit += eligible * self.algo.num_updates
        owed, self.update_credit = divmod(self.update_credit, self.algo.update_every_steps)
        return owed

    def _log(self, writer: McapLogWriter, it: int, stats: dict[str, float]) -> None:
        for tag, value in stats.items():
            writer.add_scalar(tag, value, it)

    # ----- checkpoints -----
    def save(self, path: Path, writer: McapLogWriter | None = None) -> None:
        """Write the checkpoint atomically (and with `save_buffer` the buffer, before it)."""
        state = {
            "agent": self.agent.state_dict(),
            "iterations_done": self.current_learning_iteration,
            "env_state": self.env.state_dict(),
            "generator": self.generator.get_state(),
            "agent_generator": self.agent_generator.get_state(),
            "rollout_z": self.rollout_z.state_dict(),
            "transitions": self.transitions,
            "warmup_end": self.warmup_end,
            "update_credit": self.update_credit,
            "buffer_saved": self.algo.save_buffer,
        }
        if self.algo.save_buffer:
            self._save_buffer(path.parent / BUFFER_FILE, writer)
        if writer is not None:  # logs first: a run killed after this checkpoint keeps its curves
            writer.flush()
        atomic_torch_save(state, path)
        if writer is not None:
            writer.save_model(str(path), self.current_learning_iteration)

    def _save_buffer(self, path: Path, writer: McapLogWriter | None) -> None:
        nbytes = self.buffer.save(path, tag=self.current_learning_iteration)
        print(f"replay buffer: {len(self.buffer)} transitions, {nbytes / 1e6:.1f} MB on disk -> {path}")
        if writer is not None:
            writer.add_scalar("Train/buffer_file_mb", nbytes / 1e6, self.current_learning_iteration - 1)

    def load(self, path: str | Path) -> None:
        """Continue from a checkpoint: agent, generator, rollout z's, env state, counters, and the
        buffer where one was saved (else the warm-up runs again)."""
        path = Path(path)
        loaded = load_checkpoint(path)
        algorithms.get_algorithm(self.algo.name).check_checkpoint(loaded, path)
        try:
            self.agent.load_state_dict(loaded["agent"])
            self.rollout_z.load_state_dict(loaded["rollout_z"])
            self.generator.set_state(loaded["generator"])
            if "agent_generator" in loaded:
                self.agent_generator.set_state(loaded["agent_generator"])
        except Exception as err:
            raise UserError(
                f"checkpoint {path} is corrupt or does not fit this config: {one_line(err)}"
            ) from err
        self.current_learning_iteration = int(loaded["iterations_done"])
        self.env.load_state_dict(saved_env_state(loaded))
        self.transitions = int(loaded.get("transitions", 0))
        self.warmup_end = int(loaded.get("warmup_end", self.algo.warmup_steps))
        self.update_credit = int(loaded.get("update_credit", 0))
        self._load_buffer(path.parent / BUFFER_FILE, bool(loaded.get("buffer_saved", False)))

    def _load_buffer(self, path: Path, saved: bool) -> None:
        if saved and path.is_file():
            try:
                tag = self.buffer.load(path)
            except Exception as err:
                raise UserError(f"replay buffer {path} is corrupt or does not fit: {one_line(err)}") from err
            if tag != self.current_learning_iteration:  # killed between the buffer and its checkpoint
                done = self.current_learning_iteration
                print(f"resume: {path} was saved at iteration {tag}, the checkpoint at {done}; using it")
            return
        self.warmup_end = self.transitions + self.algo.warmup_steps
        print(f"resume: no saved replay buffer; warming up again for {self.algo.warmup_steps} transitions")
