"""Compose the Hydra config tree into a typed TrainConfig, with one-line errors for bad input."""

from __future__ import annotations

from collections.abc import Sequence

from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from hydra.core.override_parser.overrides_parser import OverridesParser
from omegaconf import BooleanNode, DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from legged_rl import registry
from legged_rl.algorithms import algo_schema
from legged_rl.config import CONFIG_DIR, TrainConfig, register_configs, task_schema
from legged_rl.errors import UserError, one_line


def check_override_syntax(overrides: Sequence[str]) -> None:
    parser = OverridesParser.create()
    for item in overrides:
        try:
            parsed = parser.parse_override(item)
        except Exception as err:
            raise UserError(f"malformed override '{item}' (expected key=value): {one_line(err)}") from err
        if not parsed.key_or_group:
            raise UserError(f"malformed override '{item}' (expected key=value)")


def check_task_override(overrides: Sequence[str]) -> None:
    for item in overrides:
        key, sep, value = item.partition("=")
        if sep and key.lstrip("+~") == "task" and value not in registry.task_names():
            close = registry.close_matches(value)
            hint = f" Did you mean: {', '.join(close)}?" if close else ""
            raise UserError(
                f"unknown task '{value}'.{hint} Available tasks: {', '.join(registry.task_names())}"
            )


def override_flag(overrides: Sequence[str], key: str) -> bool:
    """The boolean `overrides` set `key` to (the last one wins; False if none), read the way the
    typed config reads it: `resume=yes`, `on`, `1` and `true` all mean True."""
    parser = OverridesParser.create()
    value: object = False
    for item in overrides:
        parsed = parser.parse_override(item)
        if parsed.key_or_group == key and not parsed.is_delete():
            value = parsed.value()
    try:
        return bool(BooleanNode(value=value)._value())
    except OmegaConfBaseException:
        raise UserError(f"{key}={value}: not a boolean (true/false, yes/no, on/off, 1/0)") from None


def compose_config(overrides: Sequence[str] = ()) -> TrainConfig:
    """Return the typed config for `overrides` (Hydra syntax, e.g. `num_envs=64`)."""
    check_override_syntax(overrides)
    check_task_override(overrides)
    register_configs()
    GlobalHydra.instance().clear()
    try:
        with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
            cfg = compose(config_name="train", overrides=list(overrides))
        return typed_config(cfg)
    except Exception as err:  # Hydra and OmegaConf raise many types; all mean "bad config input"
        raise UserError(f"bad configuration: {one_line(err)}") from err
    finally:
        GlobalHydra.instance().clear()


def typed_config(*configs: DictConfig) -> TrainConfig:
    """`configs` (a composed or saved config, then overrides) merged onto `TrainConfig`, with the task
    typed by its family's schema and the algo by its algorithm's; a wrong type or an unknown key
    raises."""
    given = OmegaConf.merge(*configs)
    # Runs from before per-family schemas were all velocity tasks.
    family = OmegaConf.select(given, "task.family", default="velocity")
    schema = OmegaConf.structured(TrainConfig)
    schema.task = OmegaConf.structured(task_schema(family))
    schema.algo = OmegaConf.structured(algo_schema(OmegaConf.select(given, "algo.name", default="")))
    try:
        return OmegaConf.to_object(OmegaConf.merge(schema, *configs))  # type: ignore[return-value]
    except OmegaConfBaseException as err:  # its message leaves out which key; Hydra's said it
        key, message = getattr(err, "full_key", None), str(err).splitlines()[0]
        raise ValueError(f"{key}: {message}" if key else message) from None
