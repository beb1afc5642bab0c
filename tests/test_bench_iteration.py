"""The iteration profile (`python -m legged_rl.bench.iteration`): every piece is timed inside the
trainer's own loop, none twice, and together they cover the iteration the trainer logs.

No wall-clock comparisons between pieces: the machine is shared.
"""

from __future__ import annotations

import pytest

from legged_rl.bench.iteration import PIECES, format_row, profile


@pytest.mark.slow
def test_the_pieces_of_an_iteration_add_up_to_it() -> None:
    result = profile(
        ["task=velocity_flat_tiny_quad", "num_envs=16", "algo.num_steps_per_env=8"], iterations=2
    )
    seconds = result["seconds"]
    assert set(seconds) == {*PIECES, "other"}
    # Every piece the loop runs took time; `other` is the loop's remainder (logging), small but >= 0.
    for piece in PIECES:
        assert seconds[piece] > 0.0, piece
    # `other` is the remainder of the logged iteration: negative if a piece were counted twice
    # (e.g. physics inside env_other), large if a piece of the loop went untimed.
    assert 0.0 <= seconds["other"] < 0.5 * result["iteration_s"]
    assert result["env_steps_per_iteration"] == 16 * 8
    assert result["env_steps_per_s"] == pytest.approx(128 / result["iteration_s"])
    row = format_row(result)
    assert row.startswith("| velocity_flat_tiny_quad | 16 | ") and row.count("|") == 11


@pytest.mark.slow
def test_the_precision_bench_times_both_updates_and_measures_the_error() -> None:
    """`bench.precision` times the update in both precisions on one stored rollout, and bfloat16's
    log-probabilities there stay close to float32's (but are not equal: autocast is on)."""
    import torch

    from legged_rl.bench.precision import compare

    overrides = ["task=velocity_flat_tiny_quad", "num_envs=16", "algo.num_steps_per_env=8", "seed=3"]
    result = compare(overrides, repeats=1)
    assert result["samples_per_update"] == 128
    assert all(s > 0.0 for s in result["update_s"].values())
    # A ratio e^d off 1 by d: far inside PPO's clip of 0.2 (measured 0.003 on the universal teacher).
    assert 0.0 < result["log_prob_abs_diff"]["mean"] < 0.05, result
    assert torch.isfinite(torch.tensor(result["value_abs_diff"]["max"]))
