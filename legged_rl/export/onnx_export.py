"""Export a run's policy to one self-contained ONNX file carrying the metadata contract.

The graph is rsl-rl-lib's own ONNX view of the actor (observation normaliser included, mean action
out). Every contract key is a `metadata_props` entry holding JSON, so the sim2sim evaluator (and a
deployment) can rebuild observations and the PD law without our code or config.
"""

from __future__ import annotations

import logging
import os
import warnings
from dataclasses import asdict
from pathlib import Path

import numpy as np
import onnx
import onnxruntime as ort
import torch
from rsl_rl.models import MLPModel

from legged_rl.compose import UserError, one_line
from legged_rl.config import TrainConfig
from legged_rl.envs import observations as obs_terms
from legged_rl.envs.legged_env import LeggedEnv
from legged_rl.eval.contract import CONTRACT_VERSION, Contract
from legged_rl.train import latest_checkpoint, load_run_config, make_env, rsl_rl_config

PARITY_TOLERANCE = 1e-5


def build_contract(cfg: TrainConfig, env: LeggedEnv) -> Contract:
    robot, task = cfg.robot, cfg.task
    n = len(robot.joint_names)
    observation = [
        {
            "name": t.name,
            "size": int(obs_terms.ALL_TERMS[t.name](env).shape[-1]),
            "scale": t.scale,
            "clip": t.clip,
        }
        for t in task.policy_obs
    ]
    return Contract(
        version=CONTRACT_VERSION,
        task=task.name,
        robot=robot.name,
        default_model=robot.mjcf,
        target_model=robot.sim2sim_mjcf,
        joint_names=list(robot.joint_names),
        default_joint_pos=list(robot.default_joint_pos),
        action_scale=[robot.action_scale] * n,
        kp=list(robot.kp),
        kd=list(robot.kd),
        torque_limit=list(robot.torque_limit),
        control_dt_s=robot.sim_dt_s * robot.decimation,
        sim_dt_s=robot.sim_dt_s,
        integrator=robot.integrator,
        observation=observation,
        history_length=1,
        command_ranges={
            "lin_vel_x": list(task.commands.lin_vel_x),
            "lin_vel_y": list(task.commands.lin_vel_y),
            "ang_vel_yaw": list(task.commands.ang_vel_yaw),
        },
        command_resample_s=task.commands.resample_s,
        standing_fraction=task.commands.standing_fraction,
        init_base_height_m=robot.init_base_height_m,
        min_base_height_m=robot.min_base_height_m,
        max_tilt_rad=robot.max_tilt_rad,
        held_joints=asdict(env.held),
        gait_period_s=task.gait_period_s,
    )


def load_actor(cfg: TrainConfig, checkpoint: Path, env: LeggedEnv) -> MLPModel:
    actor_cfg = dict(rsl_rl_config(cfg)["actor"])
    actor_cfg.pop("class_name")
    actor = MLPModel(env.get_observations(), {"actor": ["policy"]}, "actor", env.num_actions, **actor_cfg)
    try:
        state = torch.load(checkpoint, weights_only=False, map_location="cpu")
        actor.load_state_dict(state["actor_state_dict"])
    except Exception as err:
        raise UserError(
            f"checkpoint {checkpoint} is corrupt or does not fit the run's config: {one_line(err)}"
        ) from err
    return actor.eval()


def export_run(run_dir: Path, out: Path | None = None, checkpoint: Path | None = None) -> Path:
    """Write `<run_dir>/policy.onnx` (or `out`) and check it against torch; returns the path."""
    cfg = load_run_config(run_dir)
    checkpoint = checkpoint or latest_checkpoint(run_dir)
    env = make_env(cfg, num_envs=1)
    actor = load_actor(cfg, checkpoint, env)
    contract = build_contract(cfg, env)
    out = out or run_dir / "policy.onnx"
    export_policy(actor, contract, out)
    return out


def export_policy(actor: MLPModel, contract: Contract, out: Path) -> None:
    graph = actor.as_onnx(verbose=False).eval()
    obs_dim = contract.obs_dim
    tmp = out.with_name(f".{out.name}.tmp")
    batch = torch.export.Dim("batch")
    with warnings.catch_warnings():
        # torch 2.13's exporter warns about its own internal pytree API; nothing for users to act on.
        warnings.simplefilter("ignore", FutureWarning)
        # ...and logs that torchvision ops are absent, which a policy MLP never uses.
        logging.getLogger("torch.onnx._internal.exporter._registration").setLevel(logging.ERROR)
        torch.onnx.export(
            graph,
            (torch.zeros(1, obs_dim),),
            str(tmp),
            input_names=["obs"],
            output_names=["actions"],
            dynamic_shapes={"x": {0: batch}},
            external_data=False,
            dynamo=True,
            verbose=False,
        )
    model = onnx.load(str(tmp))
    for key, value in contract.to_metadata().items():
        entry = model.metadata_props.add()
        entry.key, entry.value = key, value
    onnx.checker.check_model(model)
    onnx.save(model, str(tmp))
    max_diff = parity_error(graph, tmp, obs_dim)
    if max_diff >= PARITY_TOLERANCE:
        tmp.unlink()
        raise RuntimeError(f"ONNX output differs from torch by {max_diff:.2e} (>= {PARITY_TOLERANCE})")
    os.replace(tmp, out)


def parity_error(graph: torch.nn.Module, onnx_path: Path, obs_dim: int, n: int = 256, seed: int = 0) -> float:
    """Max |onnxruntime - torch| over random observations (wider than the training range)."""
    x = np.random.default_rng(seed).normal(scale=3.0, size=(n, obs_dim)).astype(np.float32)
    session = ort.InferenceSession(str(onnx_path), providers=["CPUExecutionProvider"])
    ort_out = session.run(None, {session.get_inputs()[0].name: x})[0]
    with torch.no_grad():
        torch_out = graph(torch.from_numpy(x)).numpy()
    return float(np.abs(ort_out - torch_out).max())


def read_metadata(onnx_path: Path) -> dict[str, str]:
    session = ort.InferenceSession(str(onnx_path), providers=["CPUExecutionProvider"])
    return dict(session.get_modelmeta().custom_metadata_map)
