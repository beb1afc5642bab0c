"""Issue 25's tables (scripts/stones_sweep.py, scripts/parkour_tracks.py): what they write, that a
blind policy gets no map-robustness rows, and the one-line refusal of a bad NAME=POLICY."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parents[1] / "scripts"))
import parkour_tracks  # noqa: E402
import stones_sweep  # noqa: E402

BLIND = Path(__file__).parents[1] / "assets/policies/velocity_flat_quadruped/policy.onnx"


@pytest.mark.slow  # walks the evaluator for ~20 s and draws a plot
def test_the_stones_table_has_a_cell_per_side_and_gap(tmp_path: Path, capsys) -> None:
    argv = [f"flat={BLIND}", "--sides", "0.5", "0.2", "--gaps", "0.05", "--episodes", "1", "--robustness"]
    assert stones_sweep.main([*argv, "--out", str(tmp_path)]) == 0
    result = json.loads((tmp_path / "stones.json").read_text())["policies"]["flat"]
    cells = [(c["stone_side_m"], c["stone_gap_m"], c["built"]) for c in result["grid"]]
    assert cells == [
        (0.5, 0.05, {"stone_side_m": 0.5, "stone_gap_m": 0.05}),
        (0.2, 0.05, {"stone_side_m": 0.2, "stone_gap_m": 0.05}),
    ]
    assert all(c["success"] in (0.0, 1.0) and len(c["outcomes"]) == 1 for c in result["grid"])
    assert "robustness" not in result  # no map to make worse
    assert "| flat | 5 cm |" in (tmp_path / "stones.md").read_text()
    assert (tmp_path / "stones.png").stat().st_size > 0
    assert stones_sweep.main(["flat=nowhere.onnx", "--out", str(tmp_path / "bad")]) == 2
    assert "is not NAME=POLICY" in capsys.readouterr().err


@pytest.mark.slow  # walks the evaluator
def test_the_parkour_table_gives_the_size_passed_per_walk(tmp_path: Path) -> None:
    argv = [f"flat={BLIND}", "--types", "hurdles", "--seeds", "2", "--tiles", "3"]
    assert parkour_tracks.main([*argv, "--out", str(tmp_path)]) == 0
    hurdles = json.loads((tmp_path / "parkour.json").read_text())["policies"]["flat"]["hurdles"]
    assert len(hurdles["passed_m"]) == 2 and hurdles["max_m"] == max(hurdles["passed_m"])
    # Tiles of 0, 0.5 and 1 difficulty: 2, 11 and 20 cm bars; a walk passes one of them or none.
    assert set(hurdles["passed_m"]) <= {0.0, 0.02, 0.11, 0.2}, hurdles
    assert "| flat |" in (tmp_path / "parkour.md").read_text()
