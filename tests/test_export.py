"""ONNX export: parity with torch, one self-contained file, the contract round-trips, normaliser inside."""

from __future__ import annotations

from dataclasses import fields
from pathlib import Path

import numpy as np
import onnx
import onnxruntime as ort
import pytest
import torch

from legged_rl.eval.contract import CONTRACT_VERSION, KEY_PREFIX, LEGACY_COMMAND_KEYS, Contract
from legged_rl.export.onnx_export import (
    PARITY_TOLERANCE,
    build_contract,
    export_policy,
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
    assert parity_error(graph, policy, contract.obs_dim) < PARITY_TOLERANCE <= 1e-5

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
    assert [t["name"] for t in contract.observation] == [t.name for t in cfg.task.policy_obs]
    assert contract == build_contract(cfg, env)
    # v4: the command is a {kind, params} block; the v3 velocity-only fields are gone.
    assert contract.version == CONTRACT_VERSION == 4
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
