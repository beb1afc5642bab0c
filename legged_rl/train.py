"""Training: rsl-rl-lib's OnPolicyRunner and PPO, with atomic checkpoints, MCAP logs and resume."""

from __future__ import annotations

import contextlib
import dataclasses
import io
import os
import random
import re
from datetime import datetime
from pathlib import Path

import numpy as np
import torch
import yaml
from omegaconf import OmegaConf
from rsl_rl.runners import DistillationRunner, OnPolicyRunner
from rsl_rl.utils.logger import Logger

from legged_rl import distributed, registry
from legged_rl.checkpoint import atomic_torch_save, load_checkpoint, partial_path, remove_partial_writes
from legged_rl.compose import UserError, one_line
from legged_rl.config import REPO_ROOT, TrainConfig, task_schema
from legged_rl.distributed import DistInfo
from legged_rl.envs.legged_env import LeggedEnv
from legged_rl.logging.progress import ProgressBar

CONFIG_FILE = "config.yaml"
_CHECKPOINT = re.compile(r"model_(\d+)\.pt$")
RUN_FILES = ("model_*.pt", CONFIG_FILE)  # what a run writes atomically into its folder


ALGORITHMS = ("ppo", "dreamwaq", "distillation")


def policy_group(cfg: TrainConfig) -> str:
    """The observation group a policy reads: one frame, or the stacked history."""
    return "policy_history" if cfg.task.history_length > 1 else "policy"


def actor_config(cfg: TrainConfig) -> dict:
    """rsl-rl model config of the deployed policy (PPO's actor, DreamWaq's actor, the student)."""
    a = cfg.algo
    actor = {
        "class_name": "MLPModel",
        "hidden_dims": list(a.actor_hidden_dims),
        "activation": a.activation,
        "obs_normalization": a.obs_normalization,
        "distribution_cfg": {"class_name": "GaussianDistribution", "init_std": a.init_noise_std},
    }
    if a.name == "dreamwaq":
        e = a.estimator
        actor.update(
            class_name="legged_rl.models.dreamwaq:DreamWaqActor",
            history_length=cfg.task.history_length,
            latent_dim=e.latent_dim,
            encoder_hidden_dims=list(e.encoder_hidden_dims),
            decoder_hidden_dims=list(e.decoder_hidden_dims),
        )
    return actor


def rsl_rl_config(cfg: TrainConfig, teacher: TrainConfig | None = None) -> dict:
    """The train_cfg dict rsl-rl-lib's runners expect, from our typed algo config. A distillation
    run also needs its `teacher` run's config (the teacher network's shape)."""
    a = cfg.algo
    if a.name not in ALGORITHMS:
        raise UserError(f"unknown algo '{a.name}' (known: {', '.join(ALGORITHMS)})")
    common = {
        "run_name": cfg.task.name,
        "num_steps_per_env": a.num_steps_per_env,
        "save_interval": a.save_interval,
        "logger": {"class_name": "legged_rl.logging.rsl_writer:McapLogWriter"},
    }
    if a.name == "distillation":
        if teacher is None:
            raise UserError("algo=distillation needs teacher_run=<the teacher's run folder>")
        teacher_actor = actor_config(teacher)  # the teacher labels with its mean action
        return {
            **common,
            "obs_groups": {"student": [policy_group(cfg)], "teacher": ["teacher"]},
            "algorithm": {
                "class_name": "Distillation",
                "learning_rate": a.learning_rate,
                "num_learning_epochs": a.num_learning_epochs,
                "gradient_length": a.gradient_length,
                "max_grad_norm": a.max_grad_norm,
                "loss_type": a.loss_type,
            },
            "student": actor_config(cfg),
            "teacher": teacher_actor,
        }
    algorithm = {
        "class_name": "PPO",
        "learning_rate": a.learning_rate,
        "num_learning_epochs": a.num_learning_epochs,
        "num_mini_batches": a.num_mini_batches,
        "clip_param": a.clip_param,
        "gamma": a.gamma,
        "lam": a.lam,
        "value_loss_coef": a.value_loss_coef,
        "entropy_coef": a.entropy_coef,
        "max_grad_norm": a.max_grad_norm,
        "schedule": a.schedule,
        "desired_kl": a.desired_kl,
    }
    if a.name == "dreamwaq":
        if cfg.task.history_length < 2 or not cfg.task.estimator_obs:
            raise UserError("algo=dreamwaq needs task.history_length > 1 and task.estimator_obs")
        e = a.estimator
        algorithm.update(
            class_name="legged_rl.algos.dreamwaq:DreamWaqPPO",
            velocity_loss_weight=e.velocity_loss_weight,
            reconstruction_loss_weight=e.reconstruction_loss_weight,
            kl_weight=e.kl_weight,
            estimator_learning_rate=e.learning_rate,
        )
    return {
        **common,
        "obs_groups": {"actor": [policy_group(cfg)], "critic": ["critic"]},
        "algorithm": algorithm,
        "actor": actor_config(cfg),
        "critic": {
            "class_name": "MLPModel",
            "hidden_dims": list(a.critic_hidden_dims),
            "activation": a.activation,
            "obs_normalization": a.obs_normalization,
        },
    }


class _ProgressLogger(Logger):
    """rsl-rl's Logger with its per-iteration console block replaced by a one-line progress bar."""

    bar: ProgressBar | None = None

    def log(self, it: int, start_it: int, total_it: int, **kwargs) -> None:  # type: ignore[override]
        with contextlib.redirect_stdout(io.StringIO()):
            super().log(it=it, start_it=start_it, total_it=total_it, **kwargs)
        if self.writer is None:
            return
        if self.bar is None:
            self.bar = ProgressBar(total_it, start=start_it)
        latest = self.writer.latest
        self.bar.update(it, latest.get("Perf/total_fps", 0.0), latest.get("Train/mean_reward"))

    def stop_logging_writer(self) -> None:
        if self.bar is not None:
            self.bar.close()
        super().stop_logging_writer()


class Runner(OnPolicyRunner):
    """OnPolicyRunner with atomic checkpoints that record how many iterations are done."""

    def __init__(self, env: LeggedEnv, train_cfg: dict, log_dir: str, progress: bool = True) -> None:
        super().__init__(env, train_cfg, log_dir=log_dir, device="cpu")
        if progress:
            old = self.logger
            self.logger = _ProgressLogger(
                log_dir=log_dir,
                cfg=self.cfg,
                env_cfg=env.cfg,
                num_envs=env.num_envs,
                is_distributed=self.is_distributed,
                gpu_world_size=self.gpu_world_size,
                gpu_global_rank=self.gpu_global_rank,
                device=self.device,
            )
            self.logger.git_status_repos = old.git_status_repos

    def _configure_multi_gpu(self) -> None:
        """rsl-rl's multi-GPU setup for CPU ranks under torchrun: gloo and "cpu", not NCCL and cuda:<rank>."""
        info = distributed.init()
        self.is_distributed = info.enabled
        # The Logger multiplies the collection size by this, so rank 0's throughput counts every rank.
        self.gpu_world_size = info.world_size
        self.gpu_global_rank = info.rank
        self.gpu_local_rank = info.local_rank
        if info.enabled and self.device != "cpu":
            raise ValueError(f"distributed training runs on cpu ranks, not on '{self.device}'")
        # PPO reads this to all-reduce gradients and the KL and to broadcast the adaptive learning rate.
        self.cfg["multi_gpu"] = (
            {"global_rank": info.rank, "local_rank": info.local_rank, "world_size": info.world_size}
            if info.enabled
            else None
        )

    def save(self, path: str, infos: dict | None = None) -> None:
        saved = self.alg.save()
        saved["iter"] = self.current_learning_iteration
        # rsl-rl stores the index of the last iteration run; resume needs the count done.
        saved["iterations_done"] = self.current_learning_iteration + 1
        saved["infos"] = infos
        curriculum = self.env.terrain.curriculum
        if curriculum is not None:  # a resumed rough-terrain run goes on from the rows it reached
            saved["terrain_levels"] = torch.from_numpy(curriculum.levels.copy())
        command_state = self.env.commands.state_dict()
        if command_state:  # e.g. a tracker's failure statistics per start phase
            saved["command_state"] = command_state
        # Logs first: a run killed after this checkpoint still has the curves of every iteration in it.
        flush = getattr(self.logger.writer, "flush", None)
        if callable(flush):
            flush()
        atomic_torch_save(saved, Path(path))
        self.logger.save_model(path, self.current_learning_iteration)

    def load(self, path: str, load_cfg: dict | None = None, strict: bool = True, map_location=None) -> dict:
        loaded = load_checkpoint(path)
        try:
            self.alg.load(loaded, load_cfg, strict)
        except Exception as err:
            raise UserError(
                f"checkpoint {path} is corrupt or does not fit this config: {one_line(err)}"
            ) from err
        self.current_learning_iteration = int(loaded.get("iterations_done", loaded["iter"] + 1))
        self._restore_terrain_levels(loaded.get("terrain_levels"))
        if "command_state" in loaded:
            self.env.commands.load_state_dict(loaded["command_state"])
        return loaded.get("infos")

    def _restore_terrain_levels(self, saved: torch.Tensor | None) -> None:
        """Each env's curriculum row from the checkpoint. They apply from each env's next reset.
        With another env count, the saved rows are drawn from at random, so the spread is kept."""
        curriculum = self.env.terrain.curriculum
        if saved is None or curriculum is None:
            return
        levels = np.clip(saved.numpy(), 0, curriculum.num_levels - 1)
        if len(levels) != curriculum.num_envs:
            levels = curriculum.rng.choice(levels, size=curriculum.num_envs)
        curriculum.levels[:] = levels


class StudentRunner(Runner, DistillationRunner):
    """rsl-rl's DistillationRunner (DAgger: the student acts, the frozen teacher labels every state
    it visits) with our checkpoints and logs."""

    def load_teacher(self, path: Path) -> None:
        """The teacher's weights from its PPO run's checkpoint (its actor)."""
        loaded = load_checkpoint(path)
        try:
            if "actor_state_dict" not in loaded:
                raise ValueError("not a PPO checkpoint (no actor_state_dict)")
            self.alg.load(loaded, {"teacher": True}, strict=True)
        except Exception as err:
            raise UserError(f"teacher checkpoint {path} does not fit this student: {one_line(err)}") from err


def atomic_write_text(path: Path, text: str) -> None:
    tmp = partial_path(path)
    tmp.write_text(text)
    os.replace(tmp, path)


def latest_checkpoint(run_dir: Path) -> Path:
    found = [(int(m.group(1)), p) for p in run_dir.glob("model_*.pt") if (m := _CHECKPOINT.search(p.name))]
    if not found:
        raise UserError(f"no checkpoint (model_<N>.pt) in {run_dir}")
    return max(found)[1]


def load_run_config(run_dir: Path, overrides: list[str] | None = None) -> TrainConfig:
    """The resolved config a run was trained with, optionally with `key=value` overrides on top."""
    path = run_dir / CONFIG_FILE
    if not path.is_file():
        raise UserError(f"{run_dir} is not a legged_rl run (no {CONFIG_FILE})")
    try:
        saved = OmegaConf.load(path)
        # Runs from before per-family schemas were all velocity tasks.
        family = OmegaConf.select(saved, "task.family", default="velocity")
        schema = OmegaConf.structured(TrainConfig)
        schema.task = OmegaConf.structured(task_schema(family))
        cfg = OmegaConf.merge(schema, saved, OmegaConf.from_dotlist(overrides or []))
        return OmegaConf.to_object(cfg)  # type: ignore[return-value]
    except Exception as err:
        raise UserError(f"cannot read {path}: {str(err).splitlines()[0]}") from err


def seed_everything(seed: int) -> None:
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)


def make_env(cfg: TrainConfig, num_envs: int | None = None) -> LeggedEnv:
    env_class = registry.resolve_entry_point(cfg.task.entry_point)
    return env_class(cfg, num_envs=num_envs)


def default_run_dir(cfg: TrainConfig) -> Path:
    return REPO_ROOT / "runs" / cfg.task.name / datetime.now().strftime("%Y%m%d-%H%M%S")


def rank_config(cfg: TrainConfig, info: DistInfo) -> TrainConfig:
    """One rank's config: its own env seed, and its share of the machine's cores for the backend."""
    if not info.enabled:
        return cfg
    backend = cfg.backend
    if backend.num_threads == 0:  # 0 means every core, which N ranks on one machine would oversubscribe
        backend = dataclasses.replace(backend, num_threads=distributed.threads_per_rank(info))
    return dataclasses.replace(cfg, seed=cfg.seed + info.rank, backend=backend)


def train(cfg: TrainConfig) -> Path:
    """Train (or resume) a run; returns the run folder. Under torchrun, each rank runs this."""
    info = distributed.init()
    try:
        return _train(cfg, info)
    finally:
        distributed.destroy()


def _train(cfg: TrainConfig, info: DistInfo) -> Path:
    run_dir = Path(cfg.run_dir) if cfg.run_dir else default_run_dir(cfg)
    if cfg.resume:
        if not cfg.run_dir:
            raise UserError("resume=true needs run_dir=<the run to continue>")
        checkpoint = latest_checkpoint(run_dir)
    elif run_dir.exists() and any(run_dir.glob("model_*.pt")):
        raise UserError(
            f"{run_dir} already holds a run; pass resume=true to continue it or pick another run_dir"
        )
    if info.is_main:  # only rank 0 writes the run folder
        run_dir.mkdir(parents=True, exist_ok=True)
        remove_partial_writes(run_dir, RUN_FILES)  # a killed run's unfinished checkpoint or config
    cfg = dataclasses.replace(cfg, run_dir=str(run_dir))

    if info.enabled:
        torch.set_num_threads(distributed.threads_per_rank(info))
    # Ranks explore differently (env commands, resets, action noise); rank 0's model is broadcast in learn().
    teacher = None
    if cfg.algo.name == "distillation":
        if not cfg.teacher_run:
            raise UserError("algo=distillation needs teacher_run=<the teacher's run folder>")
        teacher = load_run_config(Path(cfg.teacher_run))
        if teacher.algo.name != "ppo" or teacher.task.history_length != 1:
            raise UserError(f"teacher run {cfg.teacher_run} is not a one-frame PPO run (a teacher task)")
        # The student's envs compute the teacher's own observation terms for it to label with.
        cfg = dataclasses.replace(
            cfg, task=dataclasses.replace(cfg.task, teacher_obs=teacher.task.policy_obs)
        )
    seed_everything(cfg.seed + info.rank)
    env = make_env(rank_config(cfg, info))
    runner_class = StudentRunner if teacher is not None else Runner
    # rsl-rl prints whole network summaries on construction; the config in the MCAP has them.
    with contextlib.redirect_stdout(io.StringIO()):
        runner = runner_class(env, rsl_rl_config(cfg, teacher), log_dir=str(run_dir), progress=cfg.progress)
    runner.add_git_repo_to_log(str(REPO_ROOT))
    if cfg.resume:
        runner.load(str(checkpoint))
    elif teacher is not None:
        runner.load_teacher(latest_checkpoint(Path(cfg.teacher_run)))
    remaining = cfg.max_iterations - runner.current_learning_iteration
    if remaining <= 0:
        raise UserError(
            f"run already has {runner.current_learning_iteration} iterations; raise max_iterations"
        )
    # Written only once the run is sure to go ahead: a failed resume leaves the run as it was.
    if info.is_main:
        config_text = yaml.safe_dump(OmegaConf.to_container(OmegaConf.structured(cfg)))
        atomic_write_text(run_dir / CONFIG_FILE, config_text)
        envs = f"{info.world_size} x {env.num_envs}" if info.enabled else f"{env.num_envs}"
        print(f"training {cfg.task.name}: {envs} envs, {cfg.max_iterations} iterations -> {run_dir}")
    runner.learn(num_learning_iterations=remaining)
    return run_dir
