"""rsl-rl-lib's pluggable logger writing the run's MCAP (kept apart so the evaluator needs no torch)."""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

from rsl_rl.utils import LogWriter

from legged_rl.logging.code_version import git_state
from legged_rl.logging.mcap_log import McapLog, next_segment, to_jsonable


class McapLogWriter(LogWriter):
    """rsl-rl log writer storing ``<log_dir>/train.mcap``.

    Use with ``cfg["logger"] = {"class_name": "legged_rl.logging.rsl_writer:McapLogWriter"}``; it
    works standalone too. ``latest`` holds the last value of every tag (read by the progress bar).
    """

    def __init__(
        self, log_dir: str | os.PathLike[str], filename: str | None = None, flush_interval_s: float = 10.0
    ) -> None:
        self.log_dir = Path(log_dir)
        # A resumed run logs to the next segment (train.1.mcap, ...) rather than overwrite its history.
        self.path = self.log_dir / filename if filename else next_segment(self.log_dir)
        self.log = McapLog(self.path, flush_interval_s=flush_interval_s)
        self.latest: dict[str, float] = {}

    def add_scalar(self, tag: str, scalar_value: Any, global_step: int) -> None:
        # float() accepts python numbers, numpy scalars and one-element torch tensors alike.
        value = math.nan if scalar_value is None else float(scalar_value)
        self.log.scalar(tag, value, global_step)
        self.latest[tag] = value

    def store_config(self, env_cfg: dict | object, train_cfg: dict) -> None:
        revision, dirty = git_state()
        config = {
            "env_cfg": to_jsonable(env_cfg),
            "train_cfg": to_jsonable(train_cfg),
            "git_revision": revision,
            "git_dirty": dirty,
        }
        self.log.record("/config", config)
        self.log.flush()  # the config is the one thing worth having even if the run dies early

    def flush(self) -> None:
        """Put every logged value on disk (a killed run keeps what was flushed)."""
        self.log.flush()

    def save_model(self, model_path: str, it: int) -> None:
        # Checkpoints live on disk already; recording where makes them findable from the log. Relative
        # to the run folder: the log travels with the folder, the machine's own paths should not.
        path = Path(model_path)
        if path.is_absolute() == self.log_dir.is_absolute() and path.is_relative_to(self.log_dir):
            path = path.relative_to(self.log_dir)
        self.log.record("/checkpoints", {"path": str(path), "iteration": int(it)})

    def stop(self) -> None:
        self.log.close()
