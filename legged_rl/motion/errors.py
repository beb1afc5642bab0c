"""`MotionError`, in a module of its own: the clip format, the data folder and the kinematics all
raise it, and none of them need import another for it."""

from __future__ import annotations

from legged_rl.errors import UserError


class MotionError(UserError):
    """A motion file or clip that cannot be used: a one-line message naming the file and the problem.

    A `UserError` (so a `ValueError`): the command line prints it as one line and exits 2."""
