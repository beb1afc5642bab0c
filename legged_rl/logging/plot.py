"""PNG plots of a run's scalar curves, one image per tag group ("Train", "Loss", ...).

Several runs plot onto the same axes, one labelled line per run, to compare trainings.
"""

from __future__ import annotations

import contextlib
import math
import os
import re
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING

from legged_rl.logging.mcap_log import RUN_FILENAME, read_run_scalars, read_scalars, run_segments

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

MISC_GROUP = "misc"  # tags without a "/" prefix
MAX_COLUMNS = 4


def find_run_mcap(run: str | os.PathLike[str]) -> Path:
    """Resolve a run folder (containing ``train.mcap``) or an ``.mcap`` file to the log file."""
    path = Path(run)
    if path.is_dir():
        candidate = path / RUN_FILENAME
        if candidate.is_file():
            return candidate
        raise FileNotFoundError(f"run folder {path} has no {RUN_FILENAME}")
    if path.is_file():
        if path.suffix == ".mcap":
            return path
        raise FileNotFoundError(f"{path} is not an .mcap file")
    raise FileNotFoundError(
        f"{path} does not exist (expected a run folder with {RUN_FILENAME} or an .mcap file)"
    )


def tag_group(tag: str) -> str:
    """The part of ``tag`` before the first "/" (``MISC_GROUP`` if there is none)."""
    head, sep, _ = tag.partition("/")
    return head if sep and head else MISC_GROUP


def load_run_curves(run: str | os.PathLike[str]) -> dict[str, list[tuple[int, float]]]:
    """Every scalar curve of a run folder (all its segments, one per resume) or of one .mcap file."""
    path = Path(run)
    curves = read_run_scalars(run_segments(path)) if path.is_dir() else {}
    return curves or read_scalars(find_run_mcap(run))


def plot_run(
    mcap_path: str | os.PathLike[str], out_dir: str | os.PathLike[str], tags: list[str] | None = None
) -> list[Path]:
    """Write ``<out_dir>/<group>.png`` for each tag group of the run; returns the written paths.

    ``tags`` restricts the plot to those exact tags; an unknown tag raises ``ValueError``.
    """
    return plot_runs({"": mcap_path}, out_dir, tags)


def plot_runs(
    runs: dict[str, str | os.PathLike[str]],
    out_dir: str | os.PathLike[str],
    tags: list[str] | None = None,
) -> list[Path]:
    """Like ``plot_run`` for several runs at once: each tag's axes carry one line per run, labelled
    with the run's key. A tag that only some runs log is drawn for those; ``tags`` names that no run
    logs raise ``ValueError``.
    """
    per_run = {label: load_run_curves(path) for label, path in runs.items()}
    colors = {label: f"C{i % 10}" for i, label in enumerate(runs)}  # a run keeps its colour on every axis
    available = list(dict.fromkeys(tag for curves in per_run.values() for tag in curves))
    if not available:
        raise ValueError(f"no scalar curves to plot in {', '.join(str(p) for p in runs.values())}")
    selected = _select_tags(available, tags)
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ValueError(f"{out} is a file; plots go into a folder")
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for group, group_tags in _group_tags(selected).items():
        series = {
            tag: {label: curves[tag] for label, curves in per_run.items() if tag in curves}
            for tag in group_tags
        }
        path = out / f"{_safe_filename(group)}.png"
        save_figure(_group_figure(group, series, colors), path)
        written.append(path)
    return written


def _select_tags(available: list[str], tags: list[str] | None) -> list[str]:
    if tags is None:
        return available
    missing = [tag for tag in tags if tag not in available]
    if missing:
        raise ValueError(f"tags not in the log: {missing}; available: {sorted(available)}")
    return list(dict.fromkeys(tags))


def _group_tags(tags: list[str]) -> dict[str, list[str]]:
    groups: dict[str, list[str]] = {}
    for tag in tags:
        groups.setdefault(tag_group(tag), []).append(tag)
    return groups


def _safe_filename(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]", "_", name).strip(".") or "group"


def _group_figure(
    group: str, curves: dict[str, dict[str, list[tuple[int, float]]]], colors: dict[str, str] | None = None
) -> Figure:
    # Figure + Agg canvas directly: no pyplot, so the process-wide backend (and anyone's GUI) is untouched.
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    columns = min(MAX_COLUMNS, math.ceil(math.sqrt(len(curves))))
    rows = math.ceil(len(curves) / columns)
    fig = Figure(figsize=(3.6 * columns, 2.6 * rows), dpi=100, layout="constrained")
    FigureCanvasAgg(fig)
    fig.suptitle(group)
    axes = fig.subplots(rows, columns, squeeze=False).ravel()
    for ax, (tag, series) in zip(axes, curves.items(), strict=False):
        _draw_curves(ax, tag, series, colors or {})
    for ax in axes[len(curves) :]:
        ax.set_visible(False)
    return fig


def _draw_curves(
    ax: Axes, tag: str, series: dict[str, list[tuple[int, float]]], colors: dict[str, str]
) -> None:
    from matplotlib.ticker import MaxNLocator

    for label, points in series.items():
        steps = [step for step, _ in points]
        values = [value for _, value in points]
        # A lone point draws no line; give short curves markers so they are visible.
        marker = "." if len(points) < 20 else None
        ax.plot(steps, values, linewidth=1.0, marker=marker, label=label or None, color=colors.get(label))
    if any(series):  # labelled runs (a comparison) get a legend; a single unlabelled run needs none
        ax.legend(fontsize=6)
    _, _, name = tag.partition("/")
    ax.set_title(name or tag, fontsize=9)
    # rsl-rl logs ".../time" tags against elapsed seconds instead of the iteration.
    against_time = tag.endswith("/time")
    ax.set_xlabel("time [s]" if against_time else "iteration", fontsize=8)
    if not against_time:
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))  # no "iteration 0.25" ticks on short runs
    ax.tick_params(labelsize=7)
    ax.grid(True, alpha=0.3)


def save_figure(fig: Figure, path: Path) -> None:
    """Write ``fig`` as a PNG at ``path`` atomically."""
    # Temp file in the same dir + os.replace: readers never see a half-written PNG.
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            fig.savefig(f, format="png")
        os.chmod(tmp, 0o644)  # mkstemp creates 0600
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
