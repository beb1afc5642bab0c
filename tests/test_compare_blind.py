"""The blind-walking comparison's bookkeeping (scripts/compare_blind.py): pass curves and summaries."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

# Importable by name, so that parallel walks can pickle the script's functions.
sys.path.insert(0, str(Path(__file__).parents[1] / "scripts"))
import compare_blind  # noqa: E402


def _walk(terrain: str, passed: float | None, outcome: str = "fell", **extra) -> dict:
    return {
        "terrain": terrain,
        "difficulty_passed": passed,
        "outcome": outcome,
        "lin_vel_rmse_mps": 0.1,
        **extra,
    }


def test_pass_curve_counts_walks_past_each_tile() -> None:
    walks = [_walk("rough", 0.4), _walk("rough", None), _walk("rough", 1.0), _walk("stairs_up", 1.0)]
    difficulties = [0.0, 0.2, 0.4, 0.6, 0.8, 1.0]
    # The walk that never left its first tile crossed none, not the difficulty-0 tile.
    assert compare_blind.pass_curve(walks, "rough", difficulties) == pytest.approx(
        [2 / 3, 2 / 3, 2 / 3, 1 / 3, 1 / 3, 1 / 3]
    )
    # 0.6 from np.linspace is 0.6000000000000001: the tolerance keeps a walk that passed it counted.
    assert compare_blind.tile_difficulties(compare_blind.TrackSettings(num_tiles=6))[3] > 0.6
    assert compare_blind.pass_curve([_walk("rough", 0.6)], "rough", [0.6000000000000001]) == [1.0]


def test_summary_pools_falls_and_estimates() -> None:
    walks = [
        _walk("rough", 0.8, "finished", estimate_rmse=0.2, estimate_zero_predictor_rmse=0.5),
        _walk("rough", None, "fell", estimate_rmse=0.4, estimate_zero_predictor_rmse=0.3),
        _walk("slope_up", 0.2, "timeout", estimate_rmse=0.0, estimate_zero_predictor_rmse=0.4),
    ]
    summary = compare_blind.summarise(walks, ["rough", "slope_up"])
    assert summary["fall_rate"] == pytest.approx(1 / 3)
    assert summary["difficulty_passed"] == pytest.approx({"rough": 0.4, "slope_up": 0.2})
    assert summary["estimate_rmse_mps"] == pytest.approx(0.2)
    assert summary["estimate_zero_predictor_rmse_mps"] == pytest.approx(0.4)
    assert compare_blind.summarise([_walk("rough", 0.2)], ["rough"])["estimate_rmse_mps"] is None


@pytest.mark.slow
def test_parallel_walks_give_the_same_results(tiny_run: Path) -> None:
    settings = compare_blind.TrackSettings(types=["rough", "stairs_up"], num_tiles=2, push_interval_s=1.0)
    policies = {"a": tiny_run / "policy.onnx", "b": tiny_run / "policy.onnx"}
    serial = compare_blind.compare(policies, None, 2, settings, jobs=1)
    parallel = compare_blind.compare(policies, None, 2, settings, jobs=2)
    assert parallel == serial
    assert [w["terrain"] for w in serial["a"]["walks"]] == ["rough", "stairs_up"] * 2
    assert serial["a"]["walks"][0] != serial["a"]["walks"][2], "each seed walks its own terrain and kicks"
