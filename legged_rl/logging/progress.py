"""Training progress bar: iteration, steps/s, mean reward and ETA on stderr."""

from __future__ import annotations

import io
import math
import sys
import time
from types import TracebackType
from typing import TextIO

from tqdm import tqdm

BAR_FORMAT = "{l_bar}{bar}| it {n_fmt}/{total_fmt} [{elapsed}<{remaining}{postfix}]"
PLAIN_NCOLS = 100


def _is_tty(stream: TextIO) -> bool:
    try:
        return stream.isatty()
    except (AttributeError, ValueError):  # closed or file-like objects without isatty
        return False


class ProgressBar:
    """tqdm bar over training iterations.

    ``total_iterations`` is the iteration count at the end of training and ``start`` the one
    training resumes from, so ETA only counts the iterations of this session. On a terminal it
    redraws in place; otherwise (log files, CI) it prints a plain line at most every
    ``log_interval_s`` seconds instead of flooding the log with carriage returns.
    """

    def __init__(
        self,
        total_iterations: int,
        start: int = 0,
        *,
        file: TextIO | None = None,
        log_interval_s: float = 30.0,
    ) -> None:
        self._out = sys.stderr if file is None else file  # resolved now so pytest's capture applies
        self._tty = _is_tty(self._out)
        self._log_interval_s = log_interval_s
        self._last_line = -math.inf
        self._pending = False
        # Off a TTY tqdm only does the bookkeeping (rate, ETA) into a sink; we print its text ourselves.
        self._bar = tqdm(
            total=total_iterations,
            initial=start,
            file=self._out if self._tty else io.StringIO(),
            unit="it",
            bar_format=BAR_FORMAT,
            dynamic_ncols=self._tty,
            ncols=None if self._tty else PLAIN_NCOLS,
            ascii=not self._tty,
        )

    def update(self, iteration: int, steps_per_s: float, mean_reward: float | None) -> None:
        """Report that 0-based ``iteration`` just finished."""
        self._bar.set_postfix_str(_postfix(steps_per_s, mean_reward), refresh=False)
        self._bar.update(iteration + 1 - self._bar.n)
        if not self._tty:
            self._pending = True
            done = self._bar.total is not None and self._bar.n >= self._bar.total
            if done or time.monotonic() - self._last_line >= self._log_interval_s:
                self._print_line()

    def close(self) -> None:
        if not self._tty and self._pending:
            self._print_line()  # the final state is worth a line even inside the interval
        self._bar.close()

    def __enter__(self) -> ProgressBar:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    def _print_line(self) -> None:
        self._out.write(str(self._bar) + "\n")
        self._out.flush()
        self._last_line = time.monotonic()
        self._pending = False


def _postfix(steps_per_s: float, mean_reward: float | None) -> str:
    reward = "-" if mean_reward is None else f"{mean_reward:.2f}"
    return f"{steps_per_s:,.0f} steps/s, reward {reward}"
