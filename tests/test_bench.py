"""`legged-rl bench`: a tiny run has every key, finite positive rates and ratios that are their quotients.

No wall-clock comparisons: the machine is shared, so which path is faster is not a test's business.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from legged_rl.bench.throughput import RATIOS, RECORD_KEYS, run_benchmark
from legged_rl.compose import UserError

MACHINE_KEYS = {"cpu_model", "cores", "python", "mujoco", "jax", "torch", "date"}
NATIVE_RATES = ("raw_rollout_sps", "rollout_ref_sps", "native_sps")


def _positive_finite(value: object) -> bool:
    return isinstance(value, float) and math.isfinite(value) and value > 0


def _check_ratios(record: dict) -> None:
    for name, (numerator, denominator) in RATIOS.items():
        if record[numerator] is None or record[denominator] is None:
            assert record[name] is None, name
        else:
            assert record[name] == pytest.approx(record[numerator] / record[denominator], rel=1e-12), name


@pytest.fixture(scope="module")
def tiny_report() -> dict:
    return run_benchmark(["tiny_quad"], [8], 0.3, skip_mjx=True, skip_ppo=False)


def test_tiny_run_has_every_key_and_consistent_ratios(tiny_report: dict) -> None:
    assert set(tiny_report["machine"]) >= MACHINE_KEYS
    (record,) = tiny_report["results"]
    assert set(RECORD_KEYS) <= set(record)
    assert (record["robot"], record["num_envs"], record["substeps"]) == ("tiny_quad", 8, 4)
    for key in (*NATIVE_RATES, "ppo_sps"):
        assert _positive_finite(record[key]), (key, record[key])
    assert record["ppo_iterations"] >= 1  # after the warm-up iteration
    # MJX skipped: null, not zero, and no note (nothing failed).
    assert record["mjx_sps"] is None and record["mjx_compile_s"] is None and record["note"] is None
    _check_ratios(record)
    json.dumps(tiny_report, allow_nan=False)  # plain JSON: no NaN or infinity sneaks in


def test_mjx_that_cannot_finish_is_null_with_a_note() -> None:
    # A timeout stands in for a configuration too big for the machine: recorded, not raised.
    report = run_benchmark(["tiny_quad"], [4], 0.1, skip_mjx=False, skip_ppo=True, mjx_timeout_s=0.5)
    (record,) = report["results"]
    assert record["mjx_sps"] is None and record["native_over_mjx"] is None
    assert "mjx: timed out" in record["note"]
    assert _positive_finite(record["native_sps"])


def test_unknown_robot_is_a_user_error() -> None:
    with pytest.raises(UserError, match="unknown robot 'nope'"):
        run_benchmark(["nope"], [8], 0.1, skip_mjx=True, skip_ppo=True)


def _table_row(stdout: str, robot: str) -> dict[str, str]:
    lines = [line for line in stdout.splitlines() if line.startswith("|")]
    header = [cell.strip() for cell in lines[0].strip("|").split("|")]
    row = next(line for line in lines[2:] if line.strip("|").split("|")[0].strip() == robot)
    return dict(zip(header, (cell.strip() for cell in row.strip("|").split("|")), strict=True))


def _number(cell: str) -> float:
    scale = {"k": 1e3, "M": 1e6}.get(cell[-1], 1.0)
    return float(cell[:-1] if scale != 1.0 else cell) * scale


def test_cli_prints_the_table_and_writes_json(tmp_path: Path) -> None:
    out = tmp_path / "bench" / "out.json"
    cmd = [sys.executable, "-m", "legged_rl.cli", "bench", "--robot", "tiny_quad", "--num-envs", "8"]
    cmd += ["--seconds", "0.2", "--skip-mjx", "--skip-ppo", "--json", str(out)]
    result = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    report = json.loads(out.read_text())
    (record,) = report["results"]
    assert set(RECORD_KEYS) <= set(record) and set(report["machine"]) >= MACHINE_KEYS
    assert record["ppo_sps"] is None and record["mjx_sps"] is None
    _check_ratios(record)
    # The printed ratio is the quotient of the printed rates (up to their 3 significant digits).
    row = _table_row(result.stdout, "tiny_quad")
    assert row["num_envs"] == "8" and row["mjx"] == "-" and row["ppo"] == "-"
    printed = _number(row["native"]) / _number(row["raw"])
    assert _number(row["native/raw"]) == pytest.approx(printed, rel=0.02)


@pytest.mark.slow
def test_mjx_part_measures_after_compile() -> None:
    report = run_benchmark(["tiny_quad"], [8], 0.3, skip_mjx=False, skip_ppo=True)
    (record,) = report["results"]
    assert _positive_finite(record["mjx_sps"]) and _positive_finite(record["mjx_compile_s"])
    _check_ratios(record)


def test_bad_cli_robot_exits_2(capsys: pytest.CaptureFixture[str]) -> None:
    from legged_rl.cli import main

    assert main(["bench", "--robot", "nope", "--skip-mjx", "--skip-ppo"]) == 2
    assert "unknown robot 'nope'" in capsys.readouterr().err
