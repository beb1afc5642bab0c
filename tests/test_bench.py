"""`legged-rl bench`: a tiny run has every key, finite positive rates and ratios that are their quotients;
a part that never finishes is a timeout, and the bench goes on.

No wall-clock comparisons: the machine is shared, so which path is faster is not a test's business.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from legged_rl.bench import throughput
from legged_rl.bench.throughput import PARTS, RATIOS, RECORD_KEYS, run_benchmark
from legged_rl.errors import UserError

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


@pytest.mark.slow
def test_tiny_run_has_every_key_and_consistent_ratios(tiny_report: dict) -> None:
    assert set(tiny_report["machine"]) >= MACHINE_KEYS
    (record,) = tiny_report["results"]
    assert set(RECORD_KEYS) <= set(record)
    assert (record["robot"], record["num_envs"], record["substeps"]) == ("tiny_quad", 8, 4)
    for key in (*NATIVE_RATES, "ppo_sps"):
        assert _positive_finite(record[key]), (key, record[key])
    assert record["ppo_iterations"] >= 1  # after the warm-up iteration
    # MJX skipped: null, not zero, and no note (nothing failed or timed out).
    assert record["mjx_sps"] is None and record["mjx_compile_s"] is None and record["note"] is None
    assert record["timed_out"] == []
    _check_ratios(record)
    json.dumps(tiny_report, allow_nan=False)  # plain JSON: no NaN or infinity sneaks in


FAKE_RATE = 1000.0


def _fake_parts(monkeypatch: pytest.MonkeyPatch, stall: set[tuple[str, str]]) -> None:
    """Child processes that answer at once with FAKE_RATE, or, for (robot, part) in `stall`, never."""

    def command(part: str, robot: str, num_envs: int, seconds: float, ppo_min_iterations: int) -> list[str]:
        if (robot, part) in stall:
            return [sys.executable, "-c", "import time; time.sleep(600)"]
        reply = {"values": dict.fromkeys(PARTS[part], FAKE_RATE), "notes": []}
        return [sys.executable, "-c", f"print({json.dumps(json.dumps(reply))})"]

    monkeypatch.setattr(throughput, "part_command", command)


@pytest.mark.slow
def test_a_part_that_hangs_is_a_timeout_and_the_rest_is_measured(monkeypatch: pytest.MonkeyPatch) -> None:
    _fake_parts(monkeypatch, stall={("tiny_quad", "mjx")})
    report = run_benchmark(["tiny_quad"], [4], 0.1, skip_mjx=False, skip_ppo=False, row_timeout_s=1.0)
    (record,) = report["results"]
    assert record["timed_out"] == ["mjx"] and record["note"] == "mjx: timeout after 1 s"
    assert record["mjx_sps"] is None and record["native_over_mjx"] is None
    # The parts before and after the hung one were measured (mjx runs last, so nothing was lost).
    assert record["native_sps"] == FAKE_RATE and record["ppo_sps"] == FAKE_RATE
    assert record["ppo_ratio"] == pytest.approx(1.0)


@pytest.mark.slow
def test_cli_reports_a_timeout_prints_every_row_and_exits_0(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    from legged_rl.cli import main

    _fake_parts(monkeypatch, stall={("tiny_quad", "mjx")})
    out = tmp_path / "bench.json"
    argv = ["bench", "--robot", "tiny_quad", "g1_feet", "--num-envs", "4", "--seconds", "0.1"]
    assert main([*argv, "--skip-ppo", "--row-timeout", "1", "--json", str(out)]) == 0
    stdout = capsys.readouterr().out
    tiny, g1 = _table_row(stdout, "tiny_quad"), _table_row(stdout, "g1_feet")
    assert tiny["mjx"] == "timeout" and tiny["compile s"] == "timeout" and tiny["native/mjx"] == "-"
    assert tiny["native"] == "1k" and g1["mjx"] == "1k" and g1["native/mjx"] == "1"
    assert "- tiny_quad x 4: mjx: timeout after 1 s" in stdout
    records = {r["robot"]: r for r in json.loads(out.read_text())["results"]}
    assert records["tiny_quad"]["timed_out"] == ["mjx"] and records["g1_feet"]["timed_out"] == []


@pytest.mark.slow
def test_mjx_env_counts_limit_mjx_and_add_their_rows(monkeypatch: pytest.MonkeyPatch) -> None:
    _fake_parts(monkeypatch, stall=set())
    report = run_benchmark(["tiny_quad"], [8], 0.1, skip_mjx=False, skip_ppo=True, mjx_env_counts=[4])
    by_envs = {r["num_envs"]: r for r in report["results"]}
    assert sorted(by_envs) == [4, 8]
    assert by_envs[4]["mjx_sps"] == FAKE_RATE and by_envs[8]["mjx_sps"] is None
    assert by_envs[8]["native_sps"] == FAKE_RATE and by_envs[8]["note"] is None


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


@pytest.mark.slow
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
