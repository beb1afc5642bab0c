"""Compose the Hydra config tree into a typed TrainConfig, with one-line errors for bad input."""

from __future__ import annotations

from collections.abc import Sequence

from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from omegaconf import OmegaConf

from legged_rl import registry
from legged_rl.config import CONFIG_DIR, TrainConfig, register_configs


class UserError(Exception):
    """Bad input from the user: printed as one line, exit code 2."""


def check_task_override(overrides: Sequence[str]) -> None:
    for item in overrides:
        key, sep, value = item.partition("=")
        if sep and key.lstrip("+~") == "task" and value not in registry.task_names():
            close = registry.close_matches(value)
            hint = f" Did you mean: {', '.join(close)}?" if close else ""
            raise UserError(
                f"unknown task '{value}'.{hint} Available tasks: {', '.join(registry.task_names())}"
            )


def compose_config(overrides: Sequence[str] = ()) -> TrainConfig:
    """Return the typed config for `overrides` (Hydra syntax, e.g. `num_envs=64`)."""
    check_task_override(overrides)
    register_configs()
    GlobalHydra.instance().clear()
    try:
        with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
            cfg = compose(config_name="train", overrides=list(overrides))
        return OmegaConf.to_object(cfg)  # type: ignore[return-value]
    except Exception as err:  # Hydra and OmegaConf raise many types; all mean "bad config input"
        raise UserError(f"bad configuration: {_first_line(err)}") from err
    finally:
        GlobalHydra.instance().clear()


def _first_line(err: BaseException) -> str:
    text = str(err).strip() or type(err).__name__
    return text.splitlines()[0]
