"""A shared checkpoint never runs code: resume, teacher loading and export refuse one that would."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest
import torch

from legged_rl.cli import main
from legged_rl.train import latest_checkpoint


class _WritesAFile:
    """Unpickling this calls os.system: what a malicious checkpoint would do."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


@pytest.fixture
def poisoned_run(tiny_run: Path, tmp_path: Path) -> tuple[Path, Path]:
    """A copy of a real run whose latest checkpoint carries a payload beside its real weights."""
    run = tmp_path / "run"
    shutil.copytree(tiny_run, run)
    checkpoint = latest_checkpoint(run)
    state = torch.load(checkpoint, weights_only=True)
    marker = tmp_path / "payload_ran"
    state["infos"] = {"note": _WritesAFile(marker)}
    torch.save(state, checkpoint)
    return run, marker


def _one_line_refusal(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert "refusing to load it" in err
    return err


def test_the_payload_would_run_under_a_plain_unpickler(poisoned_run: tuple[Path, Path]) -> None:
    run, marker = poisoned_run
    torch.load(latest_checkpoint(run), weights_only=False)
    assert marker.exists(), "the crafted checkpoint must really carry code, or the tests below prove nothing"


@pytest.mark.parametrize(
    "argv",
    [
        lambda run: ["train", f"run_dir={run}", "resume=true", "max_iterations=1", "progress=false"],
        lambda run: [
            "train",
            "algo=distillation",
            "task.history_length=3",
            f"teacher_run={run}",
            "num_envs=16",
            "max_iterations=1",
            "progress=false",
            f"run_dir={run.parent / 'student'}",
        ],
        lambda run: ["export", str(run), "--out", str(run / "exported.onnx")],
    ],
    ids=["resume", "teacher_run", "export"],
)
def test_resume_teacher_and_export_refuse_a_checkpoint_that_runs_code(
    poisoned_run: tuple[Path, Path], argv, capsys: pytest.CaptureFixture[str]
) -> None:
    run, marker = poisoned_run
    assert main(argv(run)) == 2
    _one_line_refusal(capsys)
    assert not marker.exists(), "the payload ran"
    assert not (run / "exported.onnx").exists()
