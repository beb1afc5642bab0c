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
