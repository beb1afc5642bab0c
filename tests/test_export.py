"""ONNX export: parity with torch, one self-contained file, the contract round-trips and fits
docs/contract.schema.json, normaliser inside."""

from __future__ import annotations

import json
import math
from dataclasses import fields
from pathlib import Path

import numpy as np
import onnx
import onnxruntime as ort
import pytest
import torch
from conftest import small_config

from legged_rl.config import REPO_ROOT
from legged_rl.contract.rules import ContractError
from legged_rl.contract.schema import CONTRACT_VERSION, KEY_PREFIX, LEGACY_COMMAND_KEYS, Contract
from legged_rl.errors import UserError
from legged_rl.export.onnx_export import (
    PARITY_TOLERANCE,
    build_contract,
    export_policy,
    export_run,
    load_actor,
    parity_error,
    read_metadata,
)
from legged_rl.train import latest_checkpoint, load_run_config, make_env


@pytest.fixture(scope="module")
def run(tiny_run: Path):
    cfg = load_run_config(tiny_run)
    env = make_env(cfg, num_envs=1)
    return cfg, env, tiny_run / "policy.onnx"


def _actor(tiny_run: Path, cfg, env):
    return load_actor(cfg, latest_checkpoint(tiny_run), env)


def _ort(path: Path, x: np.ndarray) -> np.ndarray:
    session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    return session.run(None, {session.get_inputs()[0].name: x})[0]


def _torch(graph: torch.nn.Module, x: np.ndarray) -> np.ndarray:
    with torch.no_grad():
        return graph(torch.from_numpy(x)).numpy()


def test_parity_with_torch(tiny_run: Path, run) -> None:
    cfg, env, policy = run
    actor = _actor(tiny_run, cfg, env)
    graph = actor.as_onnx(False).eval()
    contract = build_contract(cfg, env)
    assert parity_error(graph, policy, {"obs": contract.obs_dim}) < PARITY_TOLERANCE <= 1e-5

    x = np.random.default_rng(42).uniform(-4.0, 4.0, size=(64, contract.obs_dim)).astype(np.float32)
    out = _ort(policy, x)
    assert out.shape == (64, len(cfg.robot.joint_names))
    np.testing.assert_allclose(out, _torch(graph, x), rtol=0, atol=1e-5)
    # The ONNX graph is the actor's mean action (what the actor computes for the policy group).
    obs = env.get_observations()
    with torch.no_grad():
        mean = actor(obs).numpy()
    np.testing.assert_allclose(_ort(policy, obs["policy"].numpy()), mean, rtol=0, atol=1e-5)


def test_file_is_valid_and_self_contained(tiny_run: Path, run) -> None:
    _, _, policy = run
    onnx.checker.check_model(onnx.load(str(policy)))
    assert not list(tiny_run.glob("*.onnx.data")), "weights must be inside policy.onnx"
    assert not list(tiny_run.glob("*.data"))
    model = onnx.load(str(policy), load_external_data=False)
    for init in model.graph.initializer:
        assert init.data_location != onnx.TensorProto.EXTERNAL, init.name


def test_metadata_contract_round_trips(run) -> None:
    cfg, env, policy = run
    meta = read_metadata(policy)
    missing = [f.name for f in fields(Contract) if KEY_PREFIX + f.name not in meta]
    assert not missing
    contract = Contract.from_metadata(meta)
    assert contract.joint_names == list(cfg.robot.joint_names)
    assert contract.kp == list(cfg.robot.kp)
    assert contract.kd == list(cfg.robot.kd)
    assert contract.default_joint_pos == list(cfg.robot.default_joint_pos)
    assert [t["name"] for t in contract.observation] == [t.name for t in cfg.task.group_terms("policy")]
    assert contract == build_contract(cfg, env)
    # v4: the command is a {kind, params} block; the v3 velocity-only fields are gone.
    assert contract.version == CONTRACT_VERSION == 5
    assert not [k for k in LEGACY_COMMAND_KEYS if KEY_PREFIX + k in meta]
    c = cfg.task.commands
    assert contract.command == {
        "kind": "velocity",
        "params": {
            "lin_vel_x": list(c.lin_vel_x),
            "lin_vel_y": list(c.lin_vel_y),
            "ang_vel_yaw": list(c.ang_vel_yaw),
            "resample_s": c.resample_s,
            "standing_fraction": c.standing_fraction,
        },
    }
    # v5: how training held joints, delayed actions and reset; the success protocol. The tiny quad
    # sets no success ranges, so it is judged on its training ranges.
    assert contract.held_joints_mode == "servoed"
    assert contract.action_latency_steps == list(cfg.task.randomization.action_latency_steps)
    assert contract.reset == {
        "base_yaw_rad": [-math.pi, math.pi],
        "joint_pos_noise_rad": cfg.task.reset_joint_noise_rad,
        "base_vel_noise": cfg.task.reset_base_vel_noise,
    }
    assert cfg.task.success_command_ranges is None
    assert contract.success == {
        "episodes": 10,
        "duration_s": 20.0,
        "command_ranges": {
            k: list(v) for k, v in contract.command_params.items() if k.startswith(("lin", "ang"))
        },
        "max_lin_vel_rmse_mps": 0.2,
        "max_yaw_rate_rmse_radps": 0.3,
    }


def test_quadruped_is_judged_on_its_success_ranges_not_its_training_ones() -> None:
    cfg = small_config("task=velocity_flat_quadruped")
    contract = build_contract(cfg, make_env(cfg, num_envs=1))
    assert contract.command_params["lin_vel_y"] == [-0.5, 0.5]
    assert contract.success["command_ranges"] == {
        "lin_vel_x": [-1.0, 1.0],
        "lin_vel_y": [-0.3, 0.3],
        "ang_vel_yaw": [-1.0, 1.0],
    }
    assert contract.action_latency_steps == [0, 1]
    cfg.task.success_command_ranges = {"lin_vel_x": [-1.0, 1.0]}
    with pytest.raises(UserError, match="task.success_command_ranges has") as err:
        build_contract(cfg, make_env(cfg, num_envs=1))
    assert "\n" not in str(err.value)


# --- docs/contract.schema.json, checked by the subset of JSON Schema it uses (no jsonschema in .venv)

SCHEMA = json.loads((REPO_ROOT / "docs/contract.schema.json").read_text())
SCHEMA_KEYWORDS = {
    "$schema", "$id", "title", "description", "type", "const", "enum", "properties", "required",
    "additionalProperties", "items", "minItems", "maxItems", "maxProperties", "minimum",
    "exclusiveMinimum", "minLength", "anyOf",
}  # fmt: skip
JSON_TYPES = {
    "object": lambda v: isinstance(v, dict),
    "array": lambda v: isinstance(v, list),
    "string": lambda v: isinstance(v, str),
    "integer": lambda v: isinstance(v, int) and not isinstance(v, bool),
    "number": lambda v: isinstance(v, int | float) and not isinstance(v, bool),
    "null": lambda v: v is None,
}


def schema_errors(value, schema: dict, where: str = "") -> list[str]:
    """Where `value` breaks `schema` (the keywords above only; any other keyword is an error)."""
    unknown = set(schema) - SCHEMA_KEYWORDS
    if unknown:
        return [f"{where}: schema keywords {sorted(unknown)} are not checked"]
    if "anyOf" in schema and all(schema_errors(value, s, where) for s in schema["anyOf"]):
        return [f"{where}: fits none of anyOf"]
    if "type" in schema and not JSON_TYPES[schema["type"]](value):
        return [f"{where}: {value!r} is not {schema['type']}"]
    errors = []
    checks = {
        "const": lambda c: value == c,
        "enum": lambda e: value in e,
        "minimum": lambda m: value >= m,
        "exclusiveMinimum": lambda m: value > m,
        "minItems": lambda n: len(value) >= n,
        "maxItems": lambda n: len(value) <= n,
        "maxProperties": lambda n: len(value) <= n,
        "minLength": lambda n: len(value) >= n,
        "required": lambda keys: set(keys) <= set(value),
    }
    errors += [
        f"{where}: fails {k}={schema[k]!r}" for k, ok in checks.items() if k in schema and not ok(schema[k])
    ]
    properties = schema.get("properties", {})
    extra = schema.get("additionalProperties")
    if extra is False and set(value) - set(properties):
        errors.append(f"{where}: unexpected keys {sorted(set(value) - set(properties))}")
    if isinstance(extra, dict) and isinstance(value, dict):  # a map's values (e.g. `prompts`)
        for key in sorted(set(value) - set(properties)):
            errors += schema_errors(value[key], extra, f"{where}.{key}")
    for key, sub in properties.items():
        if isinstance(value, dict) and key in value:
            errors += schema_errors(value[key], sub, f"{where}.{key}")
    if "items" in schema:
        for i, item in enumerate(value):
            errors += schema_errors(item, schema["items"], f"{where}[{i}]")
    return errors


def _decoded(meta: dict[str, str]) -> dict:
    return {k.removeprefix(KEY_PREFIX): json.loads(v) for k, v in meta.items() if k.startswith(KEY_PREFIX)}


def test_schema_names_every_contract_field() -> None:
    assert SCHEMA["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    assert set(SCHEMA["properties"]) == set(SCHEMA["required"]) == {f.name for f in fields(Contract)}


def test_fresh_export_fits_the_schema(run) -> None:
    _, _, policy = run
    assert schema_errors(_decoded(read_metadata(policy)), SCHEMA) == []


BREAKS_SCHEMA = {
    "a missing field": lambda d: d.pop("success"),
    "an unknown field": lambda d: d.update(action_clip=1.0),
    "a wrong type": lambda d: d.update(control_dt_s="0.02"),
    "an unknown held-joint mode": lambda d: d.update(held_joints_mode="locked"),
    "a success block lacking a key": lambda d: d["success"].pop("episodes"),
    "a latency range of one": lambda d: d.update(action_latency_steps=[1]),
}


@pytest.mark.parametrize("break_it", BREAKS_SCHEMA.values(), ids=BREAKS_SCHEMA.keys())
def test_schema_refuses_a_broken_contract(run, break_it) -> None:
    _, _, policy = run
    decoded = _decoded(read_metadata(policy))
    break_it(decoded)
    assert schema_errors(decoded, SCHEMA)


def _fb(decoded: dict, *, hand_sites: bool = False, motion: bool = False) -> dict:
    """The exported contract turned into an FB (`prompt`) policy's: B's block (with two hand sites
    and their `hand_height` term) and a goal prompt, plus a 3-step motion prompt."""
    steps, d = 3, 4
    observation = [{"name": "base_height", "size": 1, "scale": 1.0, "clip": 100.0}]
    backward = {"file": "policy_backward.onnx", "observation": observation}
    if hand_sites:
        observation.append({"name": "hand_height", "size": 2, "scale": 1.0, "clip": 100.0})
        backward["hand_sites"] = [
            {"name": "left_hand", "body": "base", "offset": [0.1, 0.2, 0.0]},
            {"name": "right_hand", "body": "base", "offset": [0.1, -0.2, 0.0]},
        ]
    prompts = {"stand": {"kind": "goal", "z": [0.5] * d, "source": {}}}
    if motion:
        prompts["clip"] = {
            "kind": "motion",
            "z": [[0.5] * d for _ in range(steps)],
            "source": {"clip": "test"},
            "reference": {
                "fps": 1.0 / decoded["control_dt_s"],
                "joint_pos": [decoded["default_joint_pos"]] * steps,
                "root_pos": [[0.01 * t, 0.0, 0.3] for t in range(steps)],
                "root_quat": [[1.0, 0.0, 0.0, 0.0]] * steps,
            },
        }
    command = {"kind": "prompt", "params": {}}
    return {**decoded, "command": command, "success": {}, "backward": backward, "prompts": prompts}


@pytest.mark.parametrize("extension", ["hand_sites", "motion"])
def test_schema_admits_hand_sites_and_motion_prompts(run, extension: str) -> None:
    _, _, policy = run
    decoded = _fb(_decoded(read_metadata(policy)), **{extension: True})
    Contract(**decoded).validate()  # what the evaluator accepts...
    assert schema_errors(decoded, SCHEMA) == []  # ...the schema admits


BREAKS_FB_SCHEMA = {
    "a motion prompt without its reference": lambda d: d["prompts"]["clip"].pop("reference"),
    "a motion prompt with one flat z": lambda d: d["prompts"]["clip"].update(z=[0.5] * 4),
    "a motion reference with 3-number root_quat rows": lambda d: d["prompts"]["clip"]["reference"].update(
        root_quat=[[1.0, 0.0, 0.0]] * 3
    ),
    "a motion reference with an extra key": lambda d: d["prompts"]["clip"]["reference"].update(
        root_lin_vel=[[0.0] * 3] * 3
    ),
    "a hand site with a 2-number offset": lambda d: d["backward"]["hand_sites"][0].update(offset=[0.1, 0.2]),
    "a hand site without its body": lambda d: d["backward"]["hand_sites"][1].pop("body"),
}


@pytest.mark.parametrize("break_it", BREAKS_FB_SCHEMA.values(), ids=BREAKS_FB_SCHEMA.keys())
def test_schema_refuses_a_broken_fb_contract(run, break_it) -> None:
    _, _, policy = run
    decoded = _fb(_decoded(read_metadata(policy)), hand_sites=True, motion=True)
    break_it(decoded)
    assert schema_errors(decoded, SCHEMA)
    with pytest.raises(ContractError):  # and the evaluator refuses it too
        Contract(**decoded).validate()


def test_dynamic_batch(run) -> None:
    cfg, _, policy = run
    contract = Contract.from_metadata(read_metadata(policy))
    x = np.random.default_rng(1).normal(size=(7, contract.obs_dim)).astype(np.float32)
    out7 = _ort(policy, x)
    out1 = _ort(policy, x[3:4])
    assert out7.shape == (7, len(cfg.robot.joint_names))
    assert out1.shape == (1, len(cfg.robot.joint_names))
    np.testing.assert_allclose(out1[0], out7[3], rtol=0, atol=1e-6)


def test_observation_normaliser_is_exported(tiny_run: Path, run, tmp_path: Path) -> None:
    cfg, env, policy = run
    actor = _actor(tiny_run, cfg, env)
    norm = actor.obs_normalizer
    assert hasattr(norm, "_mean") and hasattr(norm, "_std"), "obs_normalization should be on by default"
    gen = torch.Generator().manual_seed(5)
    with torch.no_grad():
        norm._mean.copy_(torch.randn(norm._mean.shape, generator=gen))
        norm._std.copy_(0.2 + torch.rand(norm._std.shape, generator=gen))
    contract = build_contract(cfg, env)
    out_path = tmp_path / "perturbed.onnx"
    export_policy(actor, contract, out_path)

    x = np.random.default_rng(2).normal(size=(32, contract.obs_dim)).astype(np.float32)
    perturbed = _ort(out_path, x)
    assert np.abs(perturbed - _ort(policy, x)).max() > 1e-3, (
        "the normaliser's stats did not reach the ONNX graph"
    )
    np.testing.assert_allclose(perturbed, _torch(actor.as_onnx(False).eval(), x), rtol=0, atol=1e-5)
    assert not list(tmp_path.glob(".*tmp*")), "export must not leave its temporary file"


def test_export_out_makes_its_folder(tiny_run: Path, tmp_path: Path) -> None:
    out = tmp_path / "new" / "folder" / "policy.onnx"
    assert export_run(tiny_run, out) == out and out.is_file()
