"""The one error type every command turns into a one-line message and exit code 2.

Its own light module so that code the torch-free evaluator also runs (`legged_rl.terms`) can raise it
without importing Hydra; every layer imports it from here.
"""


class UserError(ValueError):
    """Bad input from the user (config, paths, files): printed as one line, exit code 2."""


# Hydra's advice lines, dropped from one-line messages.
_NOISE = ("See https://", "To append", "Config search path", "provider=", "full_key:", "object_type=")


def one_line(err: BaseException) -> str:
    """An error's message and its causes, squeezed onto one line without Hydra's boilerplate."""
    lines: list[str] = []
    while err is not None:
        for line in str(err).splitlines():
            line = line.strip()
            if line and not line.startswith(_NOISE) and line not in lines:
                lines.append(line)
        err = err.__cause__  # type: ignore[assignment]
    return "; ".join(lines[:4]) or "invalid input"
