"""One training per run folder: an exclusive lock held for the whole run.

Two trainings into one folder would interleave their checkpoints, configs and logs and both report
success. The lock is an advisory `flock` on a hidden file in the folder: the OS drops it when the
process ends, however it ends, so a killed run never leaves its folder locked (only, at worst, the
empty file, which the next run takes over).
"""

from __future__ import annotations

import contextlib
import fcntl
import os
from collections.abc import Iterator
from pathlib import Path

from legged_rl.errors import UserError

LOCK_FILE = ".legged_rl.lock"


@contextlib.contextmanager
def locked_run_folder(run_dir: Path) -> Iterator[Path]:
    """Create `run_dir` if needed and hold its lock until the block ends; another holder is
    refused with a UserError. The lock file is gone again afterwards, and a folder this call created
    is removed if the block fails before anything was written in it: a run that never started
    leaves the disk as it found it."""
    created = not run_dir.exists()
    try:
        run_dir.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise UserError(f"cannot create the run folder {run_dir}: {err.strerror}") from None
    lock_path = run_dir / LOCK_FILE
    try:
        fd = os.open(lock_path, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as err:
        if created:
            run_dir.rmdir()
        raise UserError(f"cannot write in the run folder {run_dir}: {err.strerror}") from None
    try:
        _acquire(fd, lock_path, run_dir)
        try:
            yield run_dir
        finally:
            lock_path.unlink()  # while still locked, so no one locks the file being deleted
    except BaseException:
        if created and not any(run_dir.iterdir()):
            run_dir.rmdir()
        raise
    finally:
        os.close(fd)  # closing the descriptor releases the lock


def _acquire(fd: int, lock_path: Path, run_dir: Path) -> None:
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "?"
        raise UserError(f"{run_dir} is in use by another training (pid {holder})") from None
    # The holder deletes the file as it finishes: a lock taken on a file that is no longer the one
    # at `lock_path` was taken on the deleted one, and guards nothing.
    try:
        current = os.stat(lock_path).st_ino
    except FileNotFoundError:
        current = None
    if current != os.fstat(fd).st_ino:
        raise UserError(f"{run_dir} is in use by another training (one was just finishing; try again)")
    os.ftruncate(fd, 0)
    os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
