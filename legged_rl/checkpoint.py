"""Checkpoint files: written atomically, read without running code.

A checkpoint is a pickle, and unpickling an arbitrary one runs whatever it names: a checkpoint a
stranger shares could run a shell command on `resume`, `teacher_run=` or `export`. Ours hold only
tensors and plain containers of numbers and strings, so they load with torch's restricted
unpickler (`weights_only=True`), which refuses every other global.
"""

from __future__ import annotations

import pickle
from pathlib import Path

import torch

from legged_rl.atomic import atomic_output, partial_path
from legged_rl.errors import UserError, one_line


class UnsafeCheckpointError(UserError):
    """A checkpoint that names code to run when unpickled: refused, never loaded."""


def atomic_torch_save(obj: object, path: Path) -> None:
    with atomic_output(path) as tmp:
        torch.save(obj, tmp)


def remove_partial_writes(folder: Path, names: tuple[str, ...]) -> list[Path]:
    """Delete the unfinished writes (see `partial_path`) of files named like `names` (globs) that a
    killed run left in `folder`; returns what was deleted. Only our own names: another tool's
    temp file in the same folder may belong to a write still going on."""
    removed = [tmp for name in names for tmp in folder.glob(partial_path(Path(name)).name)]
    for tmp in removed:
        tmp.unlink(missing_ok=True)
    return removed


def load_checkpoint(path: str | Path) -> dict:
    """The checkpoint's dict, loaded with torch's allow-list of tensors and plain data only."""
    path = Path(path)
    if not path.is_file():
        raise UserError(f"checkpoint not found: {path}")
    try:
        loaded = torch.load(path, weights_only=True, map_location="cpu")
    except pickle.UnpicklingError as err:
        # torch raises this for any global outside its allow-list: code, classes, functions.
        raise UnsafeCheckpointError(
            f"checkpoint {path} holds objects beyond tensors and plain data; refusing to load it"
            f" ({one_line(err).split('.')[0]})"
        ) from err
    except Exception as err:
        raise UserError(f"checkpoint {path} is corrupt: {one_line(err)}") from err
    if not isinstance(loaded, dict):
        raise UserError(f"checkpoint {path} holds a {type(loaded).__name__}, not a dict of state")
    return loaded


def saved_env_state(checkpoint: dict) -> dict:
    """The env state (`LeggedEnv.state_dict`) a checkpoint holds. Checkpoints from before
    `env_state` kept its parts at top level. Here, not in `train`: every algorithm's runner reads it."""
    if "env_state" in checkpoint:
        return checkpoint["env_state"]
    legacy = {"terrain_levels": "terrain_levels", "command_state": "commands"}
    return {new: checkpoint[old] for old, new in legacy.items() if old in checkpoint}
