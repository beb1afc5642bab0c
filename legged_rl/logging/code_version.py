"""Which commit of legged_rl a run was trained with, asked of the code's own checkout.

Never of the working directory: a run started in someone else's folder must record our commit, and
a folder's `.git/config` can name commands git runs (`core.fsmonitor`, hooks). Git is asked with
those turned off and with the user's GIT_* variables (which can point it elsewhere) removed; when
the package is installed outside a checkout there is no commit to record.
"""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

CODE_CHECKOUT = Path(__file__).resolve().parents[2]
"""The folder holding the `legged_rl` package: a git checkout for an editable install, else
site-packages (which has no `.git`)."""

_SAFE_GIT = ["git", "-c", "core.fsmonitor=false", "-c", "core.hooksPath=/dev/null", "--no-optional-locks"]
# --no-optional-locks: `git status` must not take index.lock while others use the repo.


def _git(args: list[str], checkout: Path) -> str:
    env = {k: v for k, v in os.environ.items() if not k.startswith("GIT_")}
    result = subprocess.run(
        [*_SAFE_GIT, "-C", str(checkout), *args],
        env=env,
        capture_output=True,
        text=True,
        check=True,
        timeout=10,
    )
    return result.stdout.strip()


def git_state(checkout: str | os.PathLike[str] = CODE_CHECKOUT) -> tuple[str, bool]:
    """``(HEAD sha, tracked files modified)`` of the checkout at ``checkout`` (its root: parents are
    not searched); ``("unknown", False)`` if it is not one."""
    root = Path(checkout)
    if not (root / ".git").exists():
        return "unknown", False
    try:
        revision = _git(["rev-parse", "HEAD"], root)
        dirty = bool(_git(["status", "--porcelain", "--untracked-files=no"], root))
    except (OSError, subprocess.SubprocessError):  # no git binary, or no commit yet
        return "unknown", False
    return revision, dirty
