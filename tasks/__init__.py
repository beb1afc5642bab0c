"""Task families, one folder each: locomotion (velocity), tracking, fb.

Importing any task imports this package first, and with it every module that registers reward or
termination terms (`legged_rl.terms.registry`): a task's config may name any family's terms,
whichever task was imported first. A new module of terms is listed here.
"""

from legged_rl.envs import rewards as _generic_rewards  # noqa: F401
from legged_rl.envs import terminations as _generic_terminations  # noqa: F401
from tasks.locomotion import rewards as _locomotion_rewards  # noqa: F401
from tasks.tracking import rewards as _tracking_rewards  # noqa: F401
from tasks.tracking import terminations as _tracking_terminations  # noqa: F401
