"""Atomic file writes: a file is either whole or absent, and a failed write leaves nothing behind.

Every writer of a user-visible file (checkpoints, configs, ONNX, MCAP, reports) writes to a hidden
partial file beside its target and renames it into place; any error on the way (a full disk, a
read-only folder, an interrupt) deletes the partial file. Imports nothing of the project, so the
torch-free evaluator uses it too.
"""

from __future__ import annotations

import contextlib
import json
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any


def partial_path(path: Path) -> Path:
    """Where `path` is written before its atomic rename: hidden, so a glob for the real files
    (`model_*.pt`) never picks up a write that a killed process left unfinished."""
    return path.with_name(f".{path.name}.tmp")


@contextlib.contextmanager
def atomic_output(path: str | os.PathLike[str], tmp: Path | None = None) -> Iterator[Path]:
    """Yield the partial path to write `path` through; renamed onto `path` when the block ends
    cleanly, deleted when it raises (BaseException included: Ctrl-C leaves no partial file).
    `tmp` chooses the partial file's name (a writer that needs a suffix, e.g. `.tmp.mp4`)."""
    path = Path(path)
    tmp = partial_path(path) if tmp is None else tmp
    try:
        yield tmp
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> None:
    with atomic_output(path) as tmp:
        tmp.write_bytes(data)


def atomic_write_text(path: str | os.PathLike[str], text: str) -> None:
    with atomic_output(path) as tmp:
        tmp.write_text(text)


def atomic_write_json(path: str | os.PathLike[str], obj: Any, indent: int | None = 2) -> None:
    """`obj` as strict JSON (no bare NaN or Infinity, which most parsers reject): a non-finite
    number raises ValueError before anything is written."""
    atomic_write_text(path, json.dumps(obj, indent=indent, allow_nan=False) + "\n")
