"""The console commands as a user runs them: list, export, eval and plot print where things are."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from legged_rl.registry import list_tasks, task_names

# Every test here trains or starts a process: `make test-fast` skips them.
pytestmark = pytest.mark.slow


def run_cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "legged_rl.cli", *args], cwd=cwd, capture_output=True, text=True, timeout=300
    )


def test_list_prints_every_task_name_first(tmp_path: Path) -> None:
    result = run_cli("list", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    lines = result.stdout.strip().splitlines()
    assert [line.split()[0] for line in lines] == task_names()
    for line, task in zip(lines, list_tasks(), strict=True):
        assert task.description in line


def test_export_eval_plot_commands(trained_tiny_run: Path, tmp_path: Path) -> None:
    out = tmp_path / "policy.onnx"
    result = run_cli("export", str(trained_tiny_run), "--out", str(out), cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert f"onnx: {out}" in result.stdout and out.is_file()
    # An older checkpoint of the run, named inside it; a missing one is one line, exit 2.
    first = tmp_path / "first.onnx"
    argv = ["export", str(trained_tiny_run), "--checkpoint", "model_0.pt", "--out", str(first)]
    result = run_cli(*argv, cwd=tmp_path)
    assert result.returncode == 0 and first.is_file(), result.stderr
    assert first.read_bytes() != out.read_bytes()  # other weights than the newest checkpoint's
    result = run_cli(*argv[:2], "--checkpoint", "model_7.pt", cwd=tmp_path)
    assert result.returncode == 2 and "checkpoint not found" in result.stderr, result.stderr
    assert len(result.stderr.strip().splitlines()) == 1

    eval_dir = tmp_path / "eval"
    result = run_cli(
        "eval",
        str(out),
        "--seed",
        "1",
        "--episodes",
        "1",
        "--duration",
        "2",
        "--out",
        str(eval_dir),
        cwd=tmp_path,
    )
    assert result.returncode == 0, result.stderr
    assert f"report: {eval_dir / 'report.json'}" in result.stdout
    assert (eval_dir / "report.json").is_file() and (eval_dir / "rollout.mcap").is_file()
    # Video is optional (needs offscreen GL); either it exists or the report says why not.
    video_line = next(line for line in result.stdout.splitlines() if line.startswith("video: "))
    assert (eval_dir / "video.mp4").is_file() or "unavailable" in video_line or "failed" in video_line

    result = run_cli("plot", str(trained_tiny_run), "--out", str(tmp_path / "plots"), cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    pngs = sorted((tmp_path / "plots").glob("*.png"))
    # The tiny run ends no episode, so it has loss, perf and policy curves but no reward curves yet.
    assert {"Loss.png", "Perf.png", "Policy.png"} <= {p.name for p in pngs}
    assert all(p.read_bytes().startswith(b"\x89PNG") for p in pngs)
