"""The one error type every command turns into a one-line message and exit code 2.

Its own light module so that code the torch-free evaluator also runs (`legged_rl.terms`) can raise it
without importing Hydra; `legged_rl.compose` re-exports it.
"""


class UserError(ValueError):
    """Bad input from the user (config, paths, files): printed as one line, exit code 2."""
