"""One training per run folder: an exclusive lock held for the whole run.

Two trainings into one folder would interleave their checkpoints, configs and logs and both report
success. The lock is an advisory `flock` on a hidden file in the folder: the OS drops it when the
process ends, however it ends, so a killed run never leaves its folder locked.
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
    refused with a UserError. A folder this call created is removed again if the block fails before
    anything but the lock was written in it (a run that never started leaves no empty folder)."""
    created = not run_dir.exists()
    try:
        run_dir.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise UserError(f"cannot create the run folder {run_dir}: {err.strerror}") from None
    lock_path = run_dir / LOCK_FILE
    try:
        fd = os.open(lock_path, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as err:
        raise UserError(f"cannot write in the run folder {run_dir}: {err.strerror}") from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "?"
            raise UserError(f"{run_dir} is in use by another training (pid {holder})") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        try:
            yield run_dir
        except BaseException:
            if created and [p.name for p in run_dir.iterdir()] == [LOCK_FILE]:
                lock_path.unlink()
                run_dir.rmdir()
            raise
    finally:
        os.close(fd)  # closing the descriptor releases the lock
