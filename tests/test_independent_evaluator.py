"""`legged-rl eval --success` against an evaluator written from docs/contract.md alone.

Both run the same policy with the same seed on a few short episodes; the per-episode survival
time, fall flag and lin/yaw RMSE, and the verdict, must agree (rtol 1e-9; they agree to the bit
today). Ours is run as a black box through its command line; `independent_evaluator` imports no
legged_rl.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import onnx
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
import independent_evaluator as ind  # noqa: E402

# Every test here trains or starts a process: `make test-fast` skips them.
pytestmark = pytest.mark.slow

EPISODES = 3
DURATION_S = 3.0
RTOL = 1e-9


def _short_success_copy(policy: Path, out: Path) -> Path:
    """The policy with its `success` block cut to EPISODES x DURATION_S (`--success` reads the
    protocol from the file and ignores --episodes/--duration)."""
    model = onnx.load(str(policy))
    key = "legged_rl.success"
    for prop in model.metadata_props:
        if prop.key == key:
            success = json.loads(prop.value)
            success.update(episodes=EPISODES, duration_s=DURATION_S)
            prop.value = json.dumps(success)
            break
    else:
        pytest.fail(f"{policy} has no {key}")
    onnx.save(model, str(out))
    return out


def _slippery_model(contract: dict, out: Path) -> Path:
    """The training MJCF with 5 % of its sliding friction: an untrained policy falls on it."""
    spec = mujoco.MjSpec.from_file(str(ind.resolve_model(contract["default_model"])))
    for geom in spec.geoms:
        geom.friction[0] *= 0.05
    out.write_text(spec.to_xml())
    return out


def _ours(policy: Path, out: Path, seed: int, model: Path | None) -> dict:
    exe = Path(sys.executable).with_name("legged-rl")
    cmd = [str(exe), "eval", str(policy), "--success", "--seed", str(seed), "--out", str(out)]
    cmd += ["--no-video"] + (["--model", str(model)] if model else [])
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    subprocess.run(cmd, check=True, env=env, capture_output=True, text=True)
    return json.loads((out / "report.json").read_text())


def _assert_same(ours: dict, mine: dict) -> None:
    assert len(ours["per_episode"]) == len(mine["per_episode"]) == EPISODES
    for o, m in zip(ours["per_episode"], mine["per_episode"], strict=True):
        where = f"episode {o['episode']}"
        assert o["fell"] == m["fell"], where
        assert o["exploded"] == m["exploded"], where
        np.testing.assert_allclose(m["survival_time_s"], o["survival_time_s"], rtol=RTOL, err_msg=where)
        for key in ("lin_vel_rmse_mps", "yaw_rate_rmse_radps"):
            np.testing.assert_allclose(m[key], o[key], rtol=RTOL, atol=0, err_msg=f"{where} {key}")
    vo, vm = ours["verdict"], mine["verdict"]
    assert vo["success"] == vm["success"]
    assert vo["checks"] == vm["checks"]
    assert vo["falls"] == vm["falls"]
    for key in ("lin_vel_rmse_mps", "yaw_rate_rmse_radps"):
        np.testing.assert_allclose(vm[key], vo[key], rtol=RTOL, atol=0, err_msg=f"verdict {key}")


@pytest.mark.parametrize("floor", ["nominal", "slippery"])
def test_independent_evaluator_matches_ours(tiny_run: Path, tmp_path: Path, floor: str) -> None:
    policy = _short_success_copy(tiny_run / "policy.onnx", tmp_path / "policy.onnx")
    contract = ind.read_contract(policy)
    model = _slippery_model(contract, tmp_path / "slippery.xml") if floor == "slippery" else None
    seed = 3

    ours = _ours(policy, tmp_path / "ours", seed, model)
    mine = ind.evaluate_success(policy, str(model) if model else None, seed=seed)
    _assert_same(ours, mine)
    if floor == "slippery":  # the fall path (survival < duration) is exercised
        assert any(p["fell"] for p in mine["per_episode"])
        assert min(p["survival_time_s"] for p in mine["per_episode"]) < DURATION_S

    # the comparison can fail: another seed gives other commands, hence other numbers
    other = ind.evaluate_success(policy, str(model) if model else None, seed=seed + 1)
    with pytest.raises(AssertionError):
        _assert_same(ours, other)
