"""The metadata contract v5: the `command` block, the v5 fields (held-joint mode, latency, reset,
success), reading v2-v4 files, and the command-kind registry."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import onnx
import pytest

from legged_rl.config import REPO_ROOT
from legged_rl.contract import kinds as contract_kinds
from legged_rl.contract.rules import ContractError, KindSchema
from legged_rl.contract.schema import (
    CONTRACT_VERSION,
    FIELD_SINCE,
    KEY_PREFIX,
    LEGACY_COMMAND_KEYS,
    READABLE_VERSIONS,
    Contract,
)
from legged_rl.contract.velocity import OLDER_VELOCITY_RESET, success_block
from legged_rl.eval import kinds
from legged_rl.eval.policy import load_policy
from legged_rl.eval.schedules import CommandSchedule
from legged_rl.eval.scorers import Scorer
from legged_rl.eval.sim2sim import EvalSettings, evaluate
from legged_rl.eval.success import sim2sim_success
from legged_rl.eval.track import TrackSettings, walk_track
from legged_rl.logging.mcap_log import read_topic

# The quadruped policy shipped before contract v5, exactly as the v2 exporter wrote it.
SHIPPED = REPO_ROOT / "tests/data/velocity_flat_quadruped_v2.onnx"
VELOCITY = {
    "kind": "velocity",
    "params": {
        "lin_vel_x": [-1.0, 1.0],
        "lin_vel_y": [-0.5, 0.5],
        "ang_vel_yaw": [-1.0, 1.0],
        "resample_s": 5.0,
        "standing_fraction": 0.1,
    },
}


def _file_metadata(path: Path) -> dict[str, str]:
    return {p.key: p.value for p in onnx.load(str(path)).metadata_props}


@pytest.fixture(scope="module")
def contract() -> Contract:
    return load_policy(SHIPPED)[1]


def _legacy(contract: Contract, version: int) -> dict[str, str]:
    """`contract` as a v2, v3 or v4 exporter wrote it: without the fields added since, and (v2, v3)
    with velocity fields instead of the command block."""
    meta = contract.to_metadata()
    meta[KEY_PREFIX + "version"] = json.dumps(version)
    for name, since in FIELD_SINCE.items():
        if since > version:
            del meta[KEY_PREFIX + name]
    if version < 4:
        del meta[KEY_PREFIX + "command"]
        params = dict(contract.command_params)
        meta[KEY_PREFIX + "command_resample_s"] = json.dumps(params.pop("resample_s"))
        meta[KEY_PREFIX + "standing_fraction"] = json.dumps(params.pop("standing_fraction"))
        meta[KEY_PREFIX + "command_ranges"] = json.dumps(params)
    return meta


SUCCESS_RANGES = {"lin_vel_x": [-1.0, 1.0], "lin_vel_y": [-0.3, 0.3], "ang_vel_yaw": [-1.0, 1.0]}


@pytest.fixture(scope="module")
def v5(contract: Contract) -> Contract:
    """The shipped policy's contract with every v5 field as a fresh export writes it."""
    return dataclasses.replace(
        contract,
        held_joints_mode="servoed",
        action_latency_steps=[0, 1],
        reset={"base_yaw_rad": [-np.pi, np.pi], "joint_pos_noise_rad": 0.1, "base_vel_noise": 0.1},
        success=success_block(SUCCESS_RANGES),
    )


def test_versions() -> None:
    assert CONTRACT_VERSION == 5 and READABLE_VERSIONS == (2, 3, 4, 5)


def test_v5_round_trips(v5: Contract) -> None:
    meta = v5.to_metadata()
    assert json.loads(meta[KEY_PREFIX + "version"]) == 5
    assert json.loads(meta[KEY_PREFIX + "command"]) == v5.command
    assert not [k for k in LEGACY_COMMAND_KEYS if KEY_PREFIX + k in meta]
    assert json.loads(meta[KEY_PREFIX + "success"]) == {
        "episodes": 10,
        "duration_s": 20.0,
        "command_ranges": SUCCESS_RANGES,
        "max_lin_vel_rmse_mps": 0.2,
        "max_yaw_rate_rmse_radps": 0.3,
    }
    assert Contract.from_metadata(meta) == v5
    # Every value survives JSON: the metadata of the read-back contract is the same text.
    assert Contract.from_metadata(meta).to_metadata() == meta


@pytest.mark.parametrize("name", [k for k, since in FIELD_SINCE.items() if since == 5])
def test_v5_file_missing_a_v5_field_is_refused(v5: Contract, name: str) -> None:
    meta = v5.to_metadata()
    del meta[KEY_PREFIX + name]
    with pytest.raises(ContractError, match=f"lacks 'legged_rl.{name}'"):
        Contract.from_metadata(meta)


def test_v4_file_upgrades_with_what_older_exports_did(v5: Contract) -> None:
    meta = _legacy(v5, 4)
    assert KEY_PREFIX + "success" not in meta and KEY_PREFIX + "reset" not in meta
    upgraded = Contract.from_metadata(meta)
    assert upgraded.version == 5
    assert upgraded.held_joints_mode == "" and upgraded.action_latency_steps is None
    assert (
        upgraded.reset
        == OLDER_VELOCITY_RESET
        == {
            "base_yaw_rad": [-np.pi, np.pi],
            "joint_pos_noise_rad": 0.1,
            "base_vel_noise": 0.1,
        }
    )
    assert upgraded.success == {}
    assert upgraded == dataclasses.replace(v5, held_joints_mode="", action_latency_steps=None, success={})
    assert Contract.from_metadata(upgraded.to_metadata()) == upgraded


def test_shipped_v2_policy_reads_as_a_velocity_command(contract: Contract) -> None:
    meta = _file_metadata(SHIPPED)
    assert json.loads(meta[KEY_PREFIX + "version"]) == 2, "the shipped policy is the v2 fixture"
    assert contract.version == CONTRACT_VERSION
    assert contract.command == VELOCITY
    assert contract.command_kind == "velocity"
    assert contract.estimates == [] and contract.privileged == {}
    assert contract.success == {} and contract.reset == OLDER_VELOCITY_RESET


@pytest.mark.parametrize("version", [2, 3, 4])
def test_older_versions_are_upgraded_to_the_command_block(contract: Contract, version: int) -> None:
    meta = _legacy(contract, version)
    upgraded = Contract.from_metadata(meta)
    assert upgraded == contract
    assert upgraded.command == VELOCITY
    # The upgraded contract writes v5, which reads back the same.
    assert Contract.from_metadata(upgraded.to_metadata()) == contract


def test_older_version_missing_a_velocity_field_is_refused(contract: Contract) -> None:
    meta = _legacy(contract, 3)
    del meta[KEY_PREFIX + "standing_fraction"]
    with pytest.raises(ContractError, match="legged_rl.standing_fraction"):
        Contract.from_metadata(meta)


@pytest.mark.parametrize("version", [1, 6, "5", None, True])
def test_unreadable_version_is_refused(contract: Contract, version) -> None:
    meta = {**contract.to_metadata(), KEY_PREFIX + "version": json.dumps(version)}
    with pytest.raises(ContractError, match="this evaluator reads"):
        Contract.from_metadata(meta)


def _success(**changes) -> dict:
    return {**success_block(SUCCESS_RANGES), **changes}


BAD_SUCCESS = {
    "not a dict": [10, 20.0],
    "lacks episodes": {k: v for k, v in _success().items() if k != "episodes"},
    "unknown key": _success(min_survival_s=20.0),
    "episodes 0": _success(episodes=0),
    "episodes not whole": _success(episodes=2.5),
    "episodes a bool": _success(episodes=True),
    "duration 0": _success(duration_s=0.0),
    "threshold a string": _success(max_lin_vel_rmse_mps="0.2"),
    "negative threshold": _success(max_yaw_rate_rmse_radps=-0.3),
    "ranges lack an axis": _success(command_ranges={"lin_vel_x": [-1.0, 1.0], "lin_vel_y": [0.0, 0.0]}),
    "range reversed": _success(command_ranges={**SUCCESS_RANGES, "ang_vel_yaw": [1.0, -1.0]}),
    "range of one": _success(command_ranges={**SUCCESS_RANGES, "lin_vel_y": [0.3]}),
}


@pytest.mark.parametrize("block", BAD_SUCCESS.values(), ids=BAD_SUCCESS.keys())
def test_bad_success_block_is_refused_in_one_line(v5: Contract, block) -> None:
    meta = {**v5.to_metadata(), KEY_PREFIX + "success": json.dumps(block)}
    with pytest.raises(ContractError, match="contract 'success") as err:
        Contract.from_metadata(meta)
    assert "\n" not in str(err.value)


def test_success_block_is_for_velocity_policies_only(v5: Contract) -> None:
    prompt_policy = dataclasses.replace(v5, command={"kind": "prompt", "params": {}}, success={})
    prompt_policy.validate()
    with pytest.raises(ContractError, match="'success' is for velocity policies; a prompt policy's must be"):
        dataclasses.replace(prompt_policy, success=success_block(SUCCESS_RANGES)).validate()


BAD_V5_FIELDS = {
    "held_joints_mode": ("locked", "'held_joints_mode'"),
    "action_latency_steps": ([1, 0], "'action_latency_steps'"),
    "reset": ({"base_yaw_rad": [0.0, 0.0]}, "'reset'"),
}


@pytest.mark.parametrize("name", BAD_V5_FIELDS)
def test_bad_v5_field_is_refused_in_one_line(v5: Contract, name: str) -> None:
    value, message = BAD_V5_FIELDS[name]
    meta = {**v5.to_metadata(), KEY_PREFIX + name: json.dumps(value)}
    with pytest.raises(ContractError, match=message) as err:
        Contract.from_metadata(meta)
    assert "\n" not in str(err.value)


def _params(**changes) -> dict:
    return {**VELOCITY["params"], **changes}


MALFORMED = {
    "not a dict": [1, 2],
    "no params": {"kind": "velocity"},
    "extra key": {**VELOCITY, "speed": 1.0},
    "kind not a string": {"kind": 3, "params": VELOCITY["params"]},
    "params not a dict": {"kind": "velocity", "params": [1.0]},
    "params lack resample_s": {
        "kind": "velocity",
        "params": {k: v for k, v in _params().items() if k != "resample_s"},
    },
    "unknown param": {"kind": "velocity", "params": _params(heading=True)},
    "range reversed": {"kind": "velocity", "params": _params(lin_vel_x=[1.0, -1.0])},
    "range of three": {"kind": "velocity", "params": _params(lin_vel_y=[-1.0, 0.0, 1.0])},
    "range of strings": {"kind": "velocity", "params": _params(ang_vel_yaw=["-1", "1"])},
    "range of bools": {"kind": "velocity", "params": _params(ang_vel_yaw=[False, True])},
    "resample 0": {"kind": "velocity", "params": _params(resample_s=0.0)},
    "standing fraction 2": {"kind": "velocity", "params": _params(standing_fraction=2.0)},
}


@pytest.mark.parametrize("block", MALFORMED.values(), ids=MALFORMED.keys())
def test_malformed_command_block_is_refused(contract: Contract, block) -> None:
    meta = {**contract.to_metadata(), KEY_PREFIX + "command": json.dumps(block)}
    with pytest.raises(ContractError) as err:
        Contract.from_metadata(meta)
    assert "\n" not in str(err.value)
    assert "command" in str(err.value)


def test_missing_or_unparsable_command_block_is_refused(contract: Contract) -> None:
    meta = contract.to_metadata()
    del meta[KEY_PREFIX + "command"]
    with pytest.raises(ContractError, match="lacks 'legged_rl.command'"):
        Contract.from_metadata(meta)
    meta[KEY_PREFIX + "command"] = "{kind: velocity"
    with pytest.raises(ContractError, match="'legged_rl.command' is not valid JSON"):
        Contract.from_metadata(meta)


def test_unknown_kind_is_refused_in_one_line(contract: Contract) -> None:
    meta = {**contract.to_metadata(), KEY_PREFIX + "command": json.dumps({"kind": "x", "params": {}})}
    with pytest.raises(ContractError) as err:
        Contract.from_metadata(meta)
    assert str(err.value) == (
        "command kind 'x' is unknown to this evaluator (known: motion, motion_window, prompt, velocity)"
    )


# --- a new command kind is its schema, one schedule class and one scorer class --------------


def _validate_hold(params: dict) -> None:
    if set(params) != {"command"} or len(params["command"]) != 3:
        raise ContractError(f"hold command params are {params}; they must be {{'command': [vx, vy, yaw]}}")


class HoldSchedule(CommandSchedule):
    """The same command all episode long."""

    def __init__(self, params: dict, control_dt_s: float, rng: np.random.Generator) -> None:
        self.value = np.array(params["command"], dtype=np.float64)

    def command(self, step: int, robot) -> np.ndarray:
        return self.value


class HoldScorer(Scorer):
    """Mean forward speed, and how many steps ran."""

    def __init__(self, params: dict) -> None:
        self.vx: list[float] = []

    def reset(self, robot) -> None:
        self.vx = []

    def after_step(self, robot, step: int) -> None:
        self.vx.append(float(robot.base_velocity()[0][0]))

    def score(self, episode) -> dict:
        return {"mean_vx_mps": float(np.mean(self.vx)), "steps": len(self.vx)}


HOLD = KindSchema("hold", validate_params=_validate_hold, command_size=3)


@pytest.fixture
def hold_kind(monkeypatch: pytest.MonkeyPatch):
    monkeypatch.setattr(kinds, "_KINDS", dict(kinds._KINDS))
    monkeypatch.setattr(contract_kinds, "_SCHEMAS", dict(contract_kinds._SCHEMAS))
    kinds.register_command_kind(HOLD, schedule=HoldSchedule, scorer=HoldScorer)


def _hold_policy(contract: Contract, path: Path, params: dict) -> Path:
    model = onnx.load(str(SHIPPED))
    del model.metadata_props[:]
    held = dataclasses.replace(contract, command={"kind": "hold", "params": params})
    onnx.helper.set_model_props(model, held.to_metadata())
    onnx.save(model, str(path))
    return path


def test_a_registered_kind_drives_and_scores_the_plain_evaluation(
    hold_kind, contract: Contract, tmp_path: Path
) -> None:
    assert (
        kinds.known_kinds()
        == contract_kinds.known_kinds()
        == (
            "hold",
            "motion",
            "motion_window",
            "prompt",
            "velocity",
        )
    )
    policy = _hold_policy(contract, tmp_path / "hold.onnx", {"command": [0.4, 0.0, 0.0]})
    settings = EvalSettings(seed=0, episodes=2, duration_s=1.0, video=False)
    report = evaluate(policy, tmp_path / "eval", settings=settings)
    steps = int(round(1.0 / contract.control_dt_s))
    assert [e["steps"] for e in report["per_episode"]] == [steps, steps]
    assert report["steps"] == steps and "mean_vx_mps" in report
    assert "lin_vel_rmse_mps" not in report, "the velocity scorer belongs to the velocity kind only"
    assert report["falls"] == 0 and "mean_abs_torque_nm" in report  # the kind-free scorers still run
    commands = read_topic(tmp_path / "eval" / "rollout.mcap", "/command")
    assert len(commands) == 2 * steps
    assert {tuple(m["command"]) for m in commands} == {(0.4, 0.0, 0.0)}

    # Its params go through its own validator.
    bad = _hold_policy(contract, tmp_path / "bad.onnx", {"command": [0.4]})
    with pytest.raises(ContractError, match="hold command params"):
        load_policy(bad)
    # The velocity protocols refuse it in one line.
    with pytest.raises(ContractError, match="success protocol needs a 'velocity' policy"):
        sim2sim_success(policy, tmp_path / "success")
    with pytest.raises(ContractError, match="track walk needs a 'velocity' policy"):
        walk_track(policy, None, "rough", TrackSettings(num_tiles=2))


def test_a_kind_registers_once(hold_kind) -> None:
    with pytest.raises(ValueError, match="already registered"):
        kinds.register_command_kind(HOLD, schedule=HoldSchedule, scorer=HoldScorer)
    # Another schema under a built-in's name is refused by the contract too.
    with pytest.raises(ValueError, match="already registered"):
        contract_kinds.register_kind_schema(
            KindSchema("velocity", validate_params=_validate_hold, command_size=3)
        )
