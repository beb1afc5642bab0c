"""Algorithm registry: each training algorithm by its name (the Hydra `algo` group's `name`).

An entry says everything the rest of the code asks of an algorithm: the schema its settings are
typed with, how its runner is built, what its checkpoints hold and how its policy is exported.
`train`, `compose` and `export` look algorithms up here, so a new one is an addition:

    register(Algorithm(
        name="fb",
        schema="legged_rl.algos.fb.config:FBAlgoConfig",
        build_runner="legged_rl.algos.fb.runner:build_runner",
        checkpoint_keys=("forward_state_dict", ...),
        export=PolicyExport(role="actor", model_config="legged_rl.algos.fb.runner:actor_config"),
    ))

Hooks are callables or `module:attr` strings, resolved when first used (rsl-rl's `class_name`
way): registering imports none of an algorithm's code, so config composition and the torch-free
evaluator stay light.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

from legged_rl.config import AlgoConfig
from legged_rl.errors import UserError
from legged_rl.registry import resolve_entry_point

if TYPE_CHECKING:
    from legged_rl.config import TrainConfig

Hook = Callable[..., Any] | str
"""A callable, or the `module:attr` that names one."""


def resolve(hook: Hook) -> Any:
    return resolve_entry_point(hook) if isinstance(hook, str) else hook


class TrainingRunner(Protocol):
    """What `legged_rl.train` asks of the runner an algorithm builds."""

    current_learning_iteration: int
    """Iterations done: 0 for a fresh run, the checkpoint's count once `load` ran."""

    def load(self, path: str) -> Any:
        """Continue from this checkpoint (weights, optimiser, iterations done, env state)."""

    def learn(self, num_learning_iterations: int) -> Any:
        """Train this many more iterations, writing checkpoints and logs into the run folder."""


@dataclasses.dataclass(frozen=True)
class PolicyExport:
    """How `legged-rl export` gets an algorithm's deployed network out of a checkpoint."""

    role: str
    """The network's rsl-rl role: the checkpoint holds it as `<role>_state_dict` ("actor", "student")."""
    model_config: Hook
    """(cfg) -> the network's rsl-rl model config: {"class_name": ..., **kwargs}. The class is built
    as `cls(obs, {role: [policy group]}, role, num_actions, **kwargs)` and must have `as_onnx()`."""
    estimates: bool = False
    """The graph also outputs the estimator's prediction of the `estimator_target` group (DreamWaq)."""

    def model(self, cfg: TrainConfig) -> dict:
        return resolve(self.model_config)(cfg)


@dataclasses.dataclass(frozen=True)
class Algorithm:
    """One training algorithm."""

    name: str
    schema: type | str
    """Dataclass of its `algo` settings, with a `name` field; `load_run_config` and `compose` type
    the `algo` node with it."""
    build_runner: Hook
    """(cfg, env, run_dir: Path, progress: bool) -> a `TrainingRunner`, ready to learn from
    scratch (a fresh run) or to `load` the run's checkpoint (`cfg.resume`)."""
    checkpoint_keys: tuple[str, ...] = ()
    """Keys every checkpoint of it holds; a checkpoint without them is refused before loading."""
    export: PolicyExport | None = None
    """How its policy is exported; None: it has no ONNX export (unless `exporter` does it)."""
    exporter: Hook | None = None
    """(run_dir: Path, out: Path | None) -> the written path: a whole-run export of its own, for an
    algorithm whose deployed graph is no rsl-rl model (FB: the actor with a z input, and B);
    `legged-rl export` calls it instead of building a `PolicyExport`."""
    prepare: Hook | None = None
    """(cfg) -> cfg, before the envs are built (distillation: the teacher's observation terms)."""

    def config_schema(self) -> type:
        schema = resolve(self.schema)
        if not dataclasses.is_dataclass(schema) or "name" not in {f.name for f in dataclasses.fields(schema)}:
            raise TypeError(f"algo '{self.name}': schema {schema!r} is not a dataclass with a `name` field")
        return schema

    def prepared(self, cfg: TrainConfig) -> TrainConfig:
        return resolve(self.prepare)(cfg) if self.prepare is not None else cfg

    def make_runner(self, cfg: TrainConfig, env: Any, run_dir: Path, progress: bool) -> TrainingRunner:
        # env: the task's `LeggedEnv` (not imported: this registry sits below the envs)
        return resolve(self.build_runner)(cfg, env, run_dir, progress)

    def check_checkpoint(self, checkpoint: Mapping, path: str | Path) -> None:
        missing = [k for k in self.checkpoint_keys if k not in checkpoint]
        if missing:
            raise UserError(
                f"checkpoint {path} does not fit algo={self.name}: it has no {', '.join(missing)}"
            )

    def policy_export(self) -> PolicyExport:
        if self.export is None:
            raise UserError(f"algo={self.name} has no ONNX export")
        return self.export

    def run_exporter(self) -> Callable[..., Path] | None:
        """Its whole-run export function, or None (then `policy_export` says how it exports)."""
        return resolve(self.exporter) if self.exporter is not None else None


_REGISTERED: dict[str, Algorithm] = {}


def register(algorithm: Algorithm, replace: bool = False) -> Algorithm:
    """Add an algorithm (once per name, unless `replace`); returns it."""
    if algorithm.name in _REGISTERED and not replace:
        raise ValueError(f"algo '{algorithm.name}' is already registered")
    _REGISTERED[algorithm.name] = algorithm
    return algorithm


def unregister(name: str) -> None:
    _REGISTERED.pop(name, None)


def algorithm_names() -> list[str]:
    return list(_REGISTERED)


def get_algorithm(name: str) -> Algorithm:
    if name not in _REGISTERED:
        raise UserError(f"unknown algo '{name}' (known: {', '.join(_REGISTERED)})")
    return _REGISTERED[name]


def algo_schema(name: str) -> type:
    """The dataclass an `algo` node named `name` is typed with (as `task_schema` is for a family)."""
    return get_algorithm(name).config_schema()


# ----- the rsl-rl-lib algorithms (their runners and model configs live in legged_rl.train) -----
# rsl-rl's save() keys of each algorithm, and the iteration our Runner adds (older checkpoints lack
# its other additions: iterations_done, env_state).
_ACTOR_CRITIC_CHECKPOINT = ("actor_state_dict", "critic_state_dict", "optimizer_state_dict", "iter")

register(
    Algorithm(
        name="ppo",
        schema=AlgoConfig,
        build_runner="legged_rl.train:PPO_TRAINER",
        checkpoint_keys=_ACTOR_CRITIC_CHECKPOINT,
        export=PolicyExport(role="actor", model_config="legged_rl.train:mlp_actor_config"),
    )
)
register(
    Algorithm(
        name="dreamwaq",
        schema=AlgoConfig,
        build_runner="legged_rl.train:DREAMWAQ_TRAINER",
        checkpoint_keys=_ACTOR_CRITIC_CHECKPOINT,
        export=PolicyExport(
            role="actor", model_config="legged_rl.train:dreamwaq_actor_config", estimates=True
        ),
    )
)
register(
    Algorithm(
        name="distillation",
        schema=AlgoConfig,
        build_runner="legged_rl.train:STUDENT_TRAINER",
        checkpoint_keys=("student_state_dict", "teacher_state_dict", "optimizer_state_dict", "iter"),
        export=PolicyExport(role="student", model_config="legged_rl.train:mlp_actor_config"),
        prepare="legged_rl.train:prepare_distillation",
    )
)

register(
    Algorithm(
        name="ppo_bc",
        schema="legged_rl.algos.ppo_bc:PPOBCAlgoConfig",
        build_runner="legged_rl.train:FINETUNE_TRAINER",
        checkpoint_keys=(*_ACTOR_CRITIC_CHECKPOINT, "teacher_state_dict", "bc_updates"),
        export=PolicyExport(role="actor", model_config="legged_rl.train:mlp_actor_config"),
        prepare="legged_rl.train:prepare_distillation",
    )
)

# ----- AMP (legged_rl.algos.amp): PPO with a discriminator's style reward -----
register(
    Algorithm(
        name="amp",
        schema="legged_rl.algos.amp.config:AMPAlgoConfig",
        build_runner="legged_rl.train:AMP_TRAINER",
        checkpoint_keys=(*_ACTOR_CRITIC_CHECKPOINT, "discriminator_state_dict"),
        export=PolicyExport(role="actor", model_config="legged_rl.train:mlp_actor_config"),
    )
)

# ----- FB (legged_rl.algos.fb): reward-free, off-policy, prompted with a z -----
register(
    Algorithm(
        name="fb",
        schema="legged_rl.algos.fb.config:FBAlgoConfig",
        build_runner="legged_rl.algos.fb.runner:build_runner",
        checkpoint_keys=("agent", "iterations_done", "generator", "rollout_z"),
        exporter="legged_rl.export.fb_export:export_run",
    )
)

# ----- PPO with the attention map encoder (legged_rl.algos.attention, legged_rl.models.attention_map) -----
register(
    Algorithm(
        name="ppo_attention",
        schema="legged_rl.algos.attention:AttentionAlgoConfig",
        build_runner="legged_rl.train:ATTENTION_TRAINER",
        checkpoint_keys=_ACTOR_CRITIC_CHECKPOINT,
        export=PolicyExport(role="actor", model_config="legged_rl.train:attention_actor_config"),
    )
)

# ----- PIE (legged_rl.algos.pie, legged_rl.models.pie): a recurrent actor with its estimates -----
register(
    Algorithm(
        name="ppo_pie",
        schema="legged_rl.algos.pie:PieAlgoConfig",
        build_runner="legged_rl.train:PIE_TRAINER",
        checkpoint_keys=_ACTOR_CRITIC_CHECKPOINT,
        export=PolicyExport(role="actor", model_config="legged_rl.train:pie_actor_config", estimates=True),
    )
)
