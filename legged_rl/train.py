"""Training: any registered algorithm (legged_rl.algorithms), with atomic checkpoints, MCAP logs and
resume; and the rsl-rl-lib algorithms' runners (OnPolicyRunner and its DistillationRunner)."""

from __future__ import annotations

import contextlib
import dataclasses
import io
import random
import re
from collections.abc import Callable
from datetime import datetime
from pathlib import Path

import numpy as np
import torch
import yaml
from omegaconf import OmegaConf
from rsl_rl.runners import DistillationRunner, OnPolicyRunner
from rsl_rl.utils import resolve_class
from rsl_rl.utils.logger import Logger

from legged_rl import algorithms, distributed, registry
from legged_rl.atomic import atomic_write_text
from legged_rl.checkpoint import atomic_torch_save, load_checkpoint, remove_partial_writes, saved_env_state
from legged_rl.compose import typed_config
from legged_rl.config import REPO_ROOT, ObsGroup, TrainConfig
from legged_rl.distributed import DistInfo
from legged_rl.envs.legged_env import LeggedEnv
from legged_rl.errors import UserError, one_line
from legged_rl.logging.progress import ProgressBar
from legged_rl.run_lock import locked_run_folder
from legged_rl.terms.height_map import MAP_TERMS, grid_points, grid_shape

CONFIG_FILE = "config.yaml"
_CHECKPOINT = re.compile(r"model_(\d+)\.pt$")
RUN_FILES = ("model_*.pt", CONFIG_FILE)  # what a run writes atomically into its folder


def policy_group(cfg: TrainConfig) -> str:
    """The observation group a policy reads: one frame, or the stacked history."""
    return "policy_history" if cfg.task.history_length_of("policy") > 1 else "policy"


# ----- the rsl-rl-lib algorithms: their train_cfg dicts (registered in legged_rl.algorithms) -----
def actor_config(cfg: TrainConfig) -> dict:
    """rsl-rl model config of the deployed policy of cfg's algorithm (what its export builds)."""
    return algorithms.get_algorithm(cfg.algo.name).policy_export().model(cfg)


def mlp_actor_config(cfg: TrainConfig) -> dict:
    """An MLP Gaussian policy (PPO's actor, a distilled student)."""
    a = cfg.algo
    return {
        "class_name": "MLPModel",
        "hidden_dims": list(a.actor_hidden_dims),
        "activation": a.activation,
        "obs_normalization": a.obs_normalization,
        "distribution_cfg": {"class_name": "GaussianDistribution", "init_std": a.init_noise_std},
    }


def dreamwaq_actor_config(cfg: TrainConfig) -> dict:
    """The MLP policy behind DreamWaq's context estimator over the observation history."""
    e = cfg.algo.estimator
    return {
        **mlp_actor_config(cfg),
        "class_name": "legged_rl.models.dreamwaq:DreamWaqActor",
        "history_length": cfg.task.history_length_of("policy"),
        "latent_dim": e.latent_dim,
        "encoder_hidden_dims": list(e.encoder_hidden_dims),
        "decoder_hidden_dims": list(e.decoder_hidden_dims),
    }


def map_channels(cfg: TrainConfig) -> int:
    """How many map channels end the policy group (`height_map`, then optionally
    `height_map_mask`), where a map encoder's actor reads them; refused unless there are and the
    group is one frame."""
    names = [t.name for t in cfg.task.group_terms("policy")]
    channels = 2 if names[-2:] == list(MAP_TERMS) else 1 if names[-1:] == [MAP_TERMS[0]] else 0
    if not channels or cfg.task.history_length_of("policy") != 1:
        raise UserError(
            f"algo={cfg.algo.name} needs a one-frame policy group ending with height_map[, height_map_mask];"
            f" this one ends with {names[-2:]}"
        )
    return channels


def attention_actor_config(cfg: TrainConfig) -> dict:
    """The attention map encoder's actor (legged_rl.models.attention_map): PPO's MLP head settings,
    and the map's layout."""
    channels = map_channels(cfg)
    m, a = cfg.task.height_map, cfg.algo
    return {
        **mlp_actor_config(cfg),
        "class_name": "legged_rl.models.attention_map:AttentionMapActor",
        "map_points": grid_points(m.size_x_m, m.size_y_m, m.resolution_m, m.center_x_m).tolist(),
        "map_shape": list(grid_shape(m.size_x_m, m.size_y_m, m.resolution_m)),
        "map_channels": channels,
        "embed_dim": a.embed_dim,
        "num_heads": a.num_heads,
        "cnn_channels": list(a.cnn_channels),
        "query_hidden_dims": list(a.query_hidden_dims),
    }


def pie_actor_config(cfg: TrainConfig) -> dict:
    """PIE's recurrent actor (legged_rl.models.pie): PPO's MLP head settings, the map's layout, and
    the estimator block's latent and layers."""
    channels = map_channels(cfg)
    for group in ("estimator_target", "map_target"):
        if not cfg.task.group_terms(group):
            raise UserError(f"algo={cfg.algo.name} needs a task.observations.{group} group (PIE's targets)")
    m, a, e = cfg.task.height_map, cfg.algo, cfg.algo.estimator
    return {
        **mlp_actor_config(cfg),
        "class_name": "legged_rl.models.pie:PieActor",
        "map_shape": list(grid_shape(m.size_x_m, m.size_y_m, m.resolution_m)),
        "map_channels": channels,
        "latent_dim": e.latent_dim,
        "gru_hidden_dim": a.gru_hidden_dim,
        "map_cnn_channels": list(a.map_cnn_channels),
        "map_feature_dim": a.map_feature_dim,
        "estimator_hidden_dims": list(e.encoder_hidden_dims),
        "decoder_hidden_dims": list(e.decoder_hidden_dims),
    }


def _runner_config(cfg: TrainConfig) -> dict:
    """What every rsl-rl runner's train_cfg holds."""
    a = cfg.algo
    return {
        "run_name": cfg.task.name,
        "num_steps_per_env": a.num_steps_per_env,
        "save_interval": a.save_interval,
        "logger": {"class_name": "legged_rl.logging.rsl_writer:McapLogWriter"},
    }


def ppo_config(cfg: TrainConfig, algorithm: dict | None = None, actor: dict | None = None) -> dict:
    """PPO's train_cfg; `algorithm` and `actor` are added to (override) PPO's own sections."""
    a = cfg.algo
    ppo = {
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
        "use_mixed_precision": a.mixed_precision,
    }
    return {
        **_runner_config(cfg),
        "obs_groups": {"actor": [policy_group(cfg)], "critic": ["critic"]},
        "algorithm": {**ppo, **(algorithm or {})},
        "actor": actor or mlp_actor_config(cfg),
        "critic": {
            "class_name": "MLPModel",
            "hidden_dims": list(a.critic_hidden_dims),
            "activation": a.activation,
            "obs_normalization": a.obs_normalization,
        },
    }


def dreamwaq_config(cfg: TrainConfig) -> dict:
    """PPO with DreamWaq's β-VAE context estimator learning alongside (legged_rl.algos.dreamwaq)."""
    if cfg.task.history_length_of("policy") < 2 or not cfg.task.group_terms("estimator_target"):
        raise UserError(
            "algo=dreamwaq needs task.observations.policy.history_length > 1 and an estimator_target group"
        )
    e = cfg.algo.estimator
    estimator = {
        "class_name": "legged_rl.algos.dreamwaq:DreamWaqPPO",
        "velocity_loss_weight": e.velocity_loss_weight,
        "reconstruction_loss_weight": e.reconstruction_loss_weight,
        "kl_weight": e.kl_weight,
        "estimator_learning_rate": e.learning_rate,
    }
    return ppo_config(cfg, algorithm=estimator, actor=dreamwaq_actor_config(cfg))


def attention_config(cfg: TrainConfig) -> dict:
    """PPO with the attention map encoder as its actor (legged_rl.algos.attention)."""
    return ppo_config(cfg, actor=attention_actor_config(cfg))


def pie_config(cfg: TrainConfig) -> dict:
    """PPO with PIE's recurrent actor and its estimator loss (legged_rl.algos.pie)."""
    actor = pie_actor_config(cfg)
    e = cfg.algo.estimator
    estimator = {
        "class_name": "legged_rl.algos.pie:PiePPO",
        "velocity_loss_weight": e.velocity_loss_weight,
        "map_loss_weight": cfg.algo.map_loss_weight,
        "successor_loss_weight": e.reconstruction_loss_weight,
        "kl_weight": e.kl_weight,
        "estimator_learning_rate": e.learning_rate,
    }
    return ppo_config(cfg, algorithm=estimator, actor=actor)


def amp_config(cfg: TrainConfig) -> dict:
    """PPO with AMP's discriminator and style reward (legged_rl.algos.amp)."""
    a = cfg.algo
    amp = {
        "class_name": "legged_rl.algos.amp.ppo:AMPPPO",
        "task_weight": a.task_weight,
        "style_weight": a.style_weight,
        "discriminator": dataclasses.asdict(a.discriminator),
    }
    return ppo_config(cfg, algorithm=amp)


def teacher_config(cfg: TrainConfig) -> TrainConfig:
    """A distillation run's teacher: the config of its `teacher_run`, a one-frame PPO run."""
    if not cfg.teacher_run:
        raise UserError(f"algo={cfg.algo.name} needs teacher_run=<the teacher's run folder>")
    teacher = load_run_config(Path(cfg.teacher_run))
    if teacher.algo.name != "ppo" or teacher.task.history_length_of("policy") != 1:
        raise UserError(f"teacher run {cfg.teacher_run} is not a one-frame PPO run (a teacher task)")
    return teacher


def prepare_distillation(cfg: TrainConfig) -> TrainConfig:
    """The student's envs compute the teacher's own observation terms for it to label with."""
    teacher = teacher_config(cfg)
    teacher_group = ObsGroup(terms=teacher.task.group_terms("policy"))  # labels noise-free states
    observations = {**cfg.task.observations, "teacher": teacher_group}
    return dataclasses.replace(cfg, task=dataclasses.replace(cfg.task, observations=observations))


def distillation_config(cfg: TrainConfig, teacher: TrainConfig | None = None) -> dict:
    """A student's train_cfg; `teacher` (default: read from cfg.teacher_run) gives the teacher
    network's shape."""
    a = cfg.algo
    if teacher is None:
        teacher = teacher_config(cfg)
    return {
        **_runner_config(cfg),
        "obs_groups": {"student": [policy_group(cfg)], "teacher": ["teacher"]},
        "algorithm": {
            "class_name": "Distillation",
            "learning_rate": a.learning_rate,
            "num_learning_epochs": a.num_learning_epochs,
            "gradient_length": a.gradient_length,
            "max_grad_norm": a.max_grad_norm,
            "loss_type": a.loss_type,
            "use_mixed_precision": a.mixed_precision,
        },
        "student": mlp_actor_config(cfg),
        "teacher": actor_config(teacher),  # the teacher labels with its mean action
    }


def ppo_bc_config(cfg: TrainConfig, teacher: TrainConfig | None = None) -> dict:
    """PPO fine-tuning a distilled student next to its teacher (legged_rl.algos.ppo_bc): PPO's
    train_cfg, the BC term's schedule, and the teacher network's shape (from cfg.teacher_run)."""
    a = cfg.algo
    if teacher is None:
        teacher = teacher_config(cfg)
    bc = {
        "class_name": "legged_rl.algos.ppo_bc:BCPPO",
        "bc_weight": a.bc_weight,
        "bc_anneal_iterations": a.bc_anneal_iterations,
    }
    train_cfg = ppo_config(cfg, algorithm=bc)
    train_cfg["obs_groups"]["teacher"] = ["teacher"]
    train_cfg["teacher"] = actor_config(teacher)
    return train_cfg


def rsl_rl_config(cfg: TrainConfig, teacher: TrainConfig | None = None) -> dict:
    """The train_cfg dict rsl-rl-lib's runners expect for cfg's (rsl-rl) algorithm; a student's
    `teacher` run config may be given (else it is read from cfg.teacher_run)."""
    trainer = algorithms.resolve(algorithms.get_algorithm(cfg.algo.name).build_runner)
    if not isinstance(trainer, RslRlTrainer):
        raise UserError(f"algo={cfg.algo.name} is not an rsl-rl-lib algorithm")
    return trainer.train_config(cfg) if teacher is None else trainer.train_config(cfg, teacher)


def rsl_rl_runner(cfg: TrainConfig, env: LeggedEnv, log_dir: str, progress: bool = False) -> Runner:
    """The runner of cfg's rsl-rl-lib algorithm (its own class: AMP's feeds the expert data), built
    but not started: what benchmarks time."""
    trainer = algorithms.resolve(algorithms.get_algorithm(cfg.algo.name).build_runner)
    if not isinstance(trainer, RslRlTrainer):
        raise UserError(f"algo={cfg.algo.name} is not an rsl-rl-lib algorithm")
    return trainer.runner_class(env, trainer.train_config(cfg), log_dir=log_dir, progress=progress)


class _RunLogger(Logger):
    """rsl-rl's Logger storing the code state (the checkout's `git diff`) only when asked to, and
    writing each iteration's scalars of its `scalar_sources` too (an algorithm's own diagnostics)."""

    git_diff = False

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.scalar_sources: list[Callable[[], dict[str, float]]] = []
        """Each called after an iteration is logged: {tag: value} to write at that iteration."""

    def log(self, it: int, start_it: int, total_it: int, **kwargs) -> None:  # type: ignore[override]
        super().log(it=it, start_it=start_it, total_it=total_it, **kwargs)
        if self.writer is None:
            return
        for source in self.scalar_sources:
            for tag, value in source().items():
                self.writer.add_scalar(tag, value, it)

    def _store_code_state(self) -> list[str]:
        if not self.git_diff:
            return []
        if not (REPO_ROOT / ".git").exists():  # installed outside a checkout: no diff to take
            return []
        self.git_status_repos = [str(REPO_ROOT)]  # ours only; rsl-rl adds its own install's
        return super()._store_code_state()


class _ProgressLogger(_RunLogger):
    """The run's Logger with rsl-rl's per-iteration console block replaced by a one-line progress bar."""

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
        self.logger = (_ProgressLogger if progress else _RunLogger)(
            log_dir=log_dir,
            cfg=self.cfg,
            env_cfg=env.cfg,
            num_envs=env.num_envs,
            is_distributed=self.is_distributed,
            gpu_world_size=self.gpu_world_size,
            gpu_global_rank=self.gpu_global_rank,
            device=self.device,
        )
        self.logger.git_diff = env.cfg.log_git_diff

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
        saved["env_state"] = self.env.state_dict()  # a resumed run goes on from the curriculum it reached
        # Logs first: a run killed after this checkpoint still has the curves of every iteration in it.
        flush = getattr(self.logger.writer, "flush", None)
        if callable(flush):
            flush()
        atomic_torch_save(saved, Path(path))
        self.logger.save_model(path, self.current_learning_iteration)

    def load(self, path: str, load_cfg: dict | None = None, strict: bool = True, map_location=None) -> dict:
        loaded = load_checkpoint(path)
        algorithms.get_algorithm(self.env.cfg.algo.name).check_checkpoint(loaded, path)
        try:
            self.alg.load(loaded, load_cfg, strict)
        except Exception as err:
            raise UserError(
                f"checkpoint {path} is corrupt or does not fit this config: {one_line(err)}"
            ) from err
        self.current_learning_iteration = int(loaded.get("iterations_done", loaded["iter"] + 1))
        self.env.load_state_dict(saved_env_state(loaded))
        return loaded.get("infos")

    def start(self, cfg: TrainConfig) -> None:
        """A fresh run's starting point (a resumed one loads its checkpoint instead): rsl-rl's init,
        or the actor and critic of `init_from`."""
        if cfg.init_from:
            self.init_weights(Path(cfg.init_from))

    def init_weights(self, source: Path) -> None:
        """Actor and critic weights (observation normalisers included) from another run's checkpoint."""
        path, loaded = init_checkpoint(source)
        try:
            if "actor_state_dict" not in loaded or "critic_state_dict" not in loaded:
                raise ValueError("not a PPO checkpoint (no actor_state_dict and critic_state_dict)")
            self.alg.load(loaded, {"actor": True, "critic": True}, strict=True)
        except Exception as err:
            raise UserError(f"init_from checkpoint {path} does not fit this run: {one_line(err)}") from err


class StudentRunner(Runner, DistillationRunner):
    """rsl-rl's DistillationRunner (DAgger: the student acts, the frozen teacher labels every state
    it visits) with our checkpoints and logs."""

    def start(self, cfg: TrainConfig) -> None:
        if cfg.init_from:
            raise UserError("algo=distillation starts from teacher_run, not init_from")
        self.load_teacher(latest_checkpoint(Path(cfg.teacher_run)))

    def load_teacher(self, path: Path) -> None:
        """The teacher's weights from its PPO run's checkpoint (its actor)."""
        loaded = load_checkpoint(path)
        try:
            if "actor_state_dict" not in loaded:
                raise ValueError("not a PPO checkpoint (no actor_state_dict)")
            self.alg.load(loaded, {"teacher": True}, strict=True)
        except Exception as err:
            raise UserError(f"teacher checkpoint {path} does not fit this student: {one_line(err)}") from err


class AMPRunner(Runner):
    """The PPO runner whose algorithm gets the task's expert transitions, and whose log gets the
    discriminator's diagnostics every iteration (AMP/: expert and policy scores and accuracies, the
    gradient penalty, the style and task reward per step)."""

    def __init__(self, env: LeggedEnv, train_cfg: dict, log_dir: str, progress: bool = True) -> None:
        super().__init__(env, train_cfg, log_dir=log_dir, progress=progress)
        self.alg.attach(env.expert_transitions().rows, env.control_dt_s)
        self.logger.scalar_sources.append(
            lambda: {f"AMP/{key}": value for key, value in self.alg.statistics.items()}
        )


class FinetuneRunner(Runner):
    """PPO fine-tuning a distilled student (algo=ppo_bc): the actor starts as the student of
    `init_from` (a distillation run), and the frozen teacher of `teacher_run` labels the states of
    every rollout for the annealed behaviour-cloning term. The critic starts fresh."""

    def __init__(self, env: LeggedEnv, train_cfg: dict, log_dir: str, progress: bool = True) -> None:
        super().__init__(env, train_cfg, log_dir=log_dir, progress=progress)
        teacher_class, teacher_kwargs = resolve_class(self.cfg["teacher"])
        groups = {"teacher": self.cfg["obs_groups"]["teacher"]}
        teacher = teacher_class(env.get_observations(), groups, "teacher", env.num_actions, **teacher_kwargs)
        self.alg.attach_teacher(teacher)
        self.logger.scalar_sources.append(
            lambda: {f"BC/{key}": value for key, value in self.alg.statistics.items()}
        )

    def start(self, cfg: TrainConfig) -> None:
        if not cfg.init_from:
            raise UserError("algo=ppo_bc fine-tunes a student: give init_from=<its distillation run>")
        self.init_weights(Path(cfg.init_from))
        self.init_noise(cfg.algo.init_noise_std)
        path = latest_checkpoint(Path(cfg.teacher_run))
        try:
            self.alg.teacher.load_state_dict(load_checkpoint(path)["actor_state_dict"], strict=True)
        except Exception as err:
            raise UserError(f"teacher checkpoint {path} does not fit this run: {one_line(err)}") from err

    def init_weights(self, source: Path) -> None:
        """The actor from a distillation run's student (or a PPO run's actor), normaliser included."""
        path, loaded = init_checkpoint(source)
        state = loaded.get("student_state_dict", loaded.get("actor_state_dict"))
        try:
            if state is None:
                raise ValueError("neither a distillation nor a PPO checkpoint (no student or actor)")
            self.alg.actor.load_state_dict(state, strict=True)
        except Exception as err:
            raise UserError(f"init_from checkpoint {path} does not fit this run: {one_line(err)}") from err

    def init_noise(self, std: float) -> None:
        """The fine-tune's own exploration: DAgger's student kept the small noise it collected with."""
        with torch.no_grad():
            self.alg.actor.distribution.std_param.fill_(std)


@dataclasses.dataclass(frozen=True)
class RslRlTrainer:
    """An rsl-rl-lib algorithm's `build_runner`: its train_cfg and the runner class that runs it."""

    train_config: Callable[..., dict]
    runner_class: type[Runner] = Runner

    def __call__(self, cfg: TrainConfig, env: LeggedEnv, run_dir: Path, progress: bool) -> Runner:
        # rsl-rl prints whole network summaries on construction; the config in the MCAP has them.
        with contextlib.redirect_stdout(io.StringIO()):
            runner = self.runner_class(env, self.train_config(cfg), log_dir=str(run_dir), progress=progress)
        if not cfg.resume:
            runner.start(cfg)
        return runner


PPO_TRAINER = RslRlTrainer(ppo_config)
DREAMWAQ_TRAINER = RslRlTrainer(dreamwaq_config)
ATTENTION_TRAINER = RslRlTrainer(attention_config)
PIE_TRAINER = RslRlTrainer(pie_config)
STUDENT_TRAINER = RslRlTrainer(distillation_config, StudentRunner)
AMP_TRAINER = RslRlTrainer(amp_config, AMPRunner)
FINETUNE_TRAINER = RslRlTrainer(ppo_bc_config, FinetuneRunner)


def init_checkpoint(source: Path) -> tuple[Path, dict]:
    """`init_from`'s checkpoint (a run folder's latest, or the file itself) and its contents."""
    path = latest_checkpoint(source) if source.is_dir() else source
    if not path.is_file():
        raise UserError(f"init_from={source}: no such run folder or checkpoint")
    return path, load_checkpoint(path)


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
        where = OmegaConf.create({"run_dir": str(run_dir)})  # saved configs leave it empty
        return typed_config(OmegaConf.load(path), where, OmegaConf.from_dotlist(overrides or []))
    except Exception as err:
        raise UserError(f"cannot read {path}: {str(err).splitlines()[0]}") from err


def seed_everything(seed: int) -> None:
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)


def make_env(cfg: TrainConfig, num_envs: int | None = None) -> LeggedEnv:
    env_class = registry.task_class(cfg.task.name, cfg.task.entry_point)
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
    if cfg.init_from and cfg.resume:
        raise UserError("init_from starts a fresh run; a resumed run continues from its own weights")
    if cfg.resume and not cfg.run_dir:
        raise UserError("resume=true needs run_dir=<the run to continue>")
    run_dir = Path(cfg.run_dir) if cfg.run_dir else default_run_dir(cfg)
    # Only rank 0 writes the run folder, so only it holds the folder's lock.
    with locked_run_folder(run_dir) if info.is_main else contextlib.nullcontext():
        return _train_in(run_dir, cfg, info)


def save_run_config(run_dir: Path, cfg: TrainConfig) -> None:
    """Write `cfg` as the run's config.yaml, atomically (what `load_run_config` reads back)."""
    config_text = yaml.safe_dump(OmegaConf.to_container(OmegaConf.structured(cfg)))
    atomic_write_text(run_dir / CONFIG_FILE, config_text)


def _train_in(run_dir: Path, cfg: TrainConfig, info: DistInfo) -> Path:
    if cfg.resume:
        checkpoint = latest_checkpoint(run_dir)
    elif any(run_dir.glob("model_*.pt")):
        raise UserError(
            f"{run_dir} already holds a run; pass resume=true to continue it or pick another run_dir"
        )
    if info.is_main:
        remove_partial_writes(run_dir, RUN_FILES)  # a killed run's unfinished checkpoint or config
    # The folder is the run: what it saves (config.yaml, the log's /config) does not say where it
    # lay, which would tell whoever is given the folder the trainer's own paths.
    cfg = dataclasses.replace(cfg, run_dir="")

    if info.enabled:
        torch.set_num_threads(distributed.threads_per_rank(info))
    algorithm = algorithms.get_algorithm(cfg.algo.name)
    cfg = algorithm.prepared(cfg)
    # Ranks explore differently (env commands, resets, action noise); rank 0's model is broadcast in learn().
    seed_everything(cfg.seed + info.rank)
    env = make_env(rank_config(cfg, info))
    runner = algorithm.make_runner(cfg, env, run_dir, cfg.progress)
    if cfg.init_from and not hasattr(runner, "init_weights"):
        raise UserError(f"algo={cfg.algo.name} cannot start from init_from (PPO-style runners only)")
    if cfg.resume:
        runner.load(str(checkpoint))
    remaining = cfg.max_iterations - runner.current_learning_iteration
    if remaining <= 0:
        raise UserError(
            f"run already has {runner.current_learning_iteration} iterations; raise max_iterations"
        )
    # Written only once the run is sure to go ahead: a failed resume leaves the run as it was.
    if info.is_main:
        save_run_config(run_dir, cfg)
        envs = f"{info.world_size} x {env.num_envs}" if info.enabled else f"{env.num_envs}"
        print(f"training {cfg.task.name}: {envs} envs, {cfg.max_iterations} iterations -> {run_dir}")
    runner.learn(num_learning_iterations=remaining)
    return run_dir
