"""Shared fixtures: a small composed config and one tiny trained + exported run per session."""

from __future__ import annotations

from pathlib import Path

import pytest

from legged_rl.compose import compose_config
from legged_rl.config import TrainConfig


def small_config(*overrides: str) -> TrainConfig:
    return compose_config(["num_envs=16", "progress=false", *overrides])


@pytest.fixture
def cfg() -> TrainConfig:
    return small_config()


@pytest.fixture(scope="session")
def tiny_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 2-iteration run of the default task (untrained policy, real files), exported to ONNX."""
    from legged_rl.export.onnx_export import export_run
    from legged_rl.train import train

    run_dir = tmp_path_factory.mktemp("runs") / "tiny"
    train(small_config("max_iterations=2", f"run_dir={run_dir}", "algo.num_steps_per_env=8"))
    export_run(run_dir)
    return run_dir
