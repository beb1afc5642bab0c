"""Sim2sim success: the verdict logic, a policy known to fail, and a shipped policy that succeeds."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import onnx
import pytest
from conftest import small_config
from onnx import TensorProto, helper

from legged_rl.config import REPO_ROOT
from legged_rl.eval.sim2sim import load_policy
from legged_rl.eval.success import SuccessCriteria, criteria_for, judge, pooled_rmse, sim2sim_success
from legged_rl.export.onnx_export import build_contract
from legged_rl.sim.model import resolve_asset
from legged_rl.train import make_env

POLICIES = REPO_ROOT / "assets" / "policies"


def zero_policy(task: str, path: Path) -> Path:
    """An ONNX policy with the task's real contract whose action is always zero."""
    cfg = small_config(f"task={task}")
    contract = build_contract(cfg, make_env(cfg, num_envs=1))
    weight = helper.make_tensor(
        "w",
        TensorProto.FLOAT,
        [contract.obs_dim, contract.num_actions],
        [0.0] * (contract.obs_dim * contract.num_actions),
    )
    graph = helper.make_graph(
        [helper.make_node("MatMul", ["obs", "w"], ["actions"])],
        "zero",
        [helper.make_tensor_value_info("obs", TensorProto.FLOAT, ["batch", contract.obs_dim])],
        [helper.make_tensor_value_info("actions", TensorProto.FLOAT, ["batch", contract.num_actions])],
        [weight],
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    helper.set_model_props(model, contract.to_metadata())
    onnx.save(model, str(path))
    return path


def _episode(fell: bool, lin: float, yaw: float, t: float = 20.0) -> dict:
    return {"fell": fell, "lin_vel_rmse_mps": lin, "yaw_rate_rmse_radps": yaw, "survival_time_s": t}


def test_verdict_needs_no_fall_and_both_rmse_under_their_limits() -> None:
    criteria = SuccessCriteria()
    good = [_episode(False, 0.1, 0.2)] * 10
    assert judge({"per_episode": good, "falls": 0, "episodes": 10}, criteria)["success"]
    slow = good[:9] + [_episode(False, 0.5, 0.2)]  # pooled lin RMSE sqrt((9*0.01+0.25)/10) = 0.184
    verdict = judge({"per_episode": slow, "falls": 0, "episodes": 10}, criteria)
    assert verdict["success"] and verdict["lin_vel_rmse_mps"] == pytest.approx(np.sqrt(0.034))
    sloppy = good[:8] + [_episode(False, 0.5, 0.2)] * 2  # sqrt((8*0.01+0.5)/10) = 0.241
    assert not judge({"per_episode": sloppy, "falls": 0, "episodes": 10}, criteria)["success"]
    fell = good[:9] + [_episode(True, 0.1, 0.1, t=3.0)]
    verdict = judge({"per_episode": fell, "falls": 1, "episodes": 10}, criteria)
    assert not verdict["success"] and verdict["checks"] == {
        "no_fall": False,
        "lin_vel_rmse": True,
        "yaw_rate_rmse": True,
    }


def test_pooled_rmse_weights_episodes_by_their_length() -> None:
    episodes = [_episode(False, 1.0, 0.0, t=30.0), _episode(True, 0.0, 0.0, t=10.0)]
    assert pooled_rmse(episodes, "lin_vel_rmse_mps") == pytest.approx(np.sqrt(0.75))


def test_criteria_come_from_the_contract_success_block(tiny_run: Path) -> None:
    contract = load_policy(tiny_run / "policy.onnx")[1]
    block = {
        "episodes": 3,
        "duration_s": 7.5,
        "command_ranges": {"lin_vel_x": [-0.4, 0.8], "lin_vel_y": [-0.2, 0.2], "ang_vel_yaw": [-0.5, 0.5]},
        "max_lin_vel_rmse_mps": 0.25,
        "max_yaw_rate_rmse_radps": 0.35,
    }
    criteria = criteria_for(dataclasses.replace(contract, success=block))
    assert criteria == SuccessCriteria(3, 7.5, block["command_ranges"], 0.25, 0.35, source="contract.success")


def test_criteria_without_a_success_block_are_the_training_ranges(tiny_run: Path) -> None:
    contract = dataclasses.replace(load_policy(tiny_run / "policy.onnx")[1], success={})
    criteria = criteria_for(contract)
    params = contract.command_params
    assert criteria.source == "training ranges"
    assert criteria.command_ranges == {k: params[k] for k in ("lin_vel_x", "lin_vel_y", "ang_vel_yaw")}
    assert (criteria.episodes, criteria.duration_s) == (10, 20.0)
    assert (criteria.max_lin_vel_rmse_mps, criteria.max_yaw_rate_rmse_radps) == (0.2, 0.3)
    # Same robot name, other training ranges: other criteria (no robot-name heuristic).
    wider = {**params, "lin_vel_x": [-2.0, 2.0]}
    other = dataclasses.replace(contract, command={"kind": "velocity", "params": wider})
    assert criteria_for(other).command_ranges["lin_vel_x"] == [-2.0, 2.0]
    verdict = judge({"per_episode": [_episode(False, 0.1, 0.1)], "falls": 0, "episodes": 1}, criteria)
    assert verdict["criteria"]["source"] == "training ranges"


def test_success_protocol_runs_what_the_contract_says(tiny_run: Path, tmp_path: Path) -> None:
    from test_eval_robustness import TINY_SUCCESS, with_success_block

    policy = with_success_block(tiny_run, tmp_path / "policy.onnx", TINY_SUCCESS)
    report = sim2sim_success(policy, tmp_path / "eval")
    assert report["episodes"] == 1 and report["duration_s"] == 0.2
    assert report["command_ranges"] == TINY_SUCCESS["command_ranges"]
    assert report["verdict"]["criteria"]["source"] == "contract.success"
    assert report["verdict"]["criteria"]["max_lin_vel_rmse_mps"] == 0.5


def test_zero_policy_falls_on_the_menagerie_g1(tmp_path: Path) -> None:
    policy = zero_policy("velocity_flat_g1_legs", tmp_path / "zero.onnx")
    target = resolve_asset(small_config("task=velocity_flat_g1_legs").robot.sim2sim_mjcf)
    report = sim2sim_success(policy, tmp_path / "eval", target)
    assert report["falls"] > 0
    assert not report["verdict"]["success"] and not report["verdict"]["checks"]["no_fall"]
    assert (tmp_path / "eval" / "report.json").is_file()


SHIPPED = sorted(POLICIES.glob("*/policy.onnx"))
VELOCITY_SHIPPED = [p for p in SHIPPED if load_policy(p)[1].command_kind == "velocity"]
"""The success protocol judges velocity policies; trackers are judged in tests/test_tracking_eval.py."""


def test_pretrained_policies_are_shipped() -> None:
    assert SHIPPED, f"no */policy.onnx under {POLICIES}"


@pytest.mark.slow
@pytest.mark.parametrize("policy", VELOCITY_SHIPPED, ids=[p.parent.name for p in VELOCITY_SHIPPED])
def test_shipped_policy_succeeds_on_its_target(policy: Path, tmp_path: Path) -> None:
    contract = load_policy(policy)[1]
    assert contract.target_model, "a shipped policy names the model it was judged on"
    report = sim2sim_success(policy, tmp_path, resolve_asset(contract.target_model))
    assert report["verdict"]["success"], report["verdict"]
    # The numbers it shipped with (`eval_report.json`): bitwise on the machine class they were
    # recorded on; the tolerance lets another CPU's float rounding through, not a change of protocol
    # (an evaluator that changes the numbers on purpose regenerates the shipped reports).
    shipped = json.loads((policy.parent / "eval_report.json").read_text())
    regenerate = f"{policy.parent / 'eval_report.json'} was written by another evaluator: regenerate it"
    assert report["falls"] == shipped["falls"], regenerate
    for key in ("lin_vel_rmse_mps", "yaw_rate_rmse_radps", "mean_abs_torque_nm", "mean_mech_power_w"):
        assert report[key] == pytest.approx(shipped[key], rel=1e-3), (key, regenerate)
    assert report["verdict"]["lin_vel_rmse_mps"] == pytest.approx(
        shipped["verdict"]["lin_vel_rmse_mps"], rel=1e-3
    )
