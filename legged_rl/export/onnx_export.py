"""Export a run's policy to one self-contained ONNX file carrying the metadata contract.

The graph is rsl-rl-lib's own ONNX view of the actor (observation normaliser included, mean action
out). Every contract key is a `metadata_props` entry holding JSON, so the sim2sim evaluator (and a
deployment) can rebuild observations and the PD law without our code or config.
"""

from __future__ import annotations

import logging
import math
import os
import warnings
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np
import onnx
import onnxruntime as ort
import torch
from rsl_rl.models import MLPModel
from rsl_rl.utils import resolve_callable

from legged_rl.algorithms import get_algorithm
from legged_rl.checkpoint import load_checkpoint, partial_path
from legged_rl.config import TrainConfig
from legged_rl.contract.schema import CONTRACT_VERSION, Contract
from legged_rl.contract.velocity import VELOCITY_AXES, success_block
from legged_rl.envs import observations as obs_terms
from legged_rl.envs.commands import CommandTerm
from legged_rl.envs.legged_env import LeggedEnv
from legged_rl.errors import UserError, one_line
from legged_rl.terms.height_map import MAP_TERMS, grid_shape
from legged_rl.train import latest_checkpoint, load_run_config, make_env, policy_group

PARITY_TOLERANCE = 1e-5


def _outputs_estimates(cfg: TrainConfig) -> bool:
    """Whether the exported graph also outputs the estimator's prediction (DreamWaq); an algorithm
    that exports through its own `exporter` (FB) estimates nothing."""
    export = get_algorithm(cfg.algo.name).export
    return export is not None and export.estimates


def build_contract(cfg: TrainConfig, env: LeggedEnv) -> Contract:
    robot, task = cfg.robot, cfg.task
    if task.observations["policy"].shape:
        raise UserError("the contract has no 2-D observation yet: export needs a flat policy group")
    observation = [
        {
            "name": t.name,
            "size": int(obs_terms.ALL_TERMS[t.name](env).shape[-1]),
            "scale": t.scale,
            "clip": t.clip,
        }
        for t in task.group_terms("policy")
    ]
    contract = Contract(
        version=CONTRACT_VERSION,
        task=task.name,
        robot=robot.name,
        default_model=robot.mjcf,
        target_model=robot.sim2sim_mjcf,
        joint_names=list(robot.joint_names),
        default_joint_pos=list(robot.default_joint_pos),
        action_scale=robot.action_scales(),
        kp=list(robot.kp),
        kd=list(robot.kd),
        torque_limit=list(robot.torque_limit),
        control_dt_s=robot.sim_dt_s * robot.decimation,
        sim_dt_s=robot.sim_dt_s,
        integrator=robot.integrator,
        observation=observation,
        history_length=task.history_length_of("policy"),
        command=command_block(cfg, env),
        init_base_height_m=robot.init_base_height_m,
        min_base_height_m=robot.min_base_height_m,
        max_tilt_rad=robot.max_tilt_rad,
        held_joints=asdict(env.held),
        gait_period_s=task.gait_period_s,
        estimates=[
            {"name": t.name, "size": int(obs_terms.ALL_TERMS[t.name](env).shape[-1]), "scale": t.scale}
            for t in task.group_terms("estimator_target")
        ]
        if _outputs_estimates(cfg)
        else [],
        privileged=privileged_info(cfg, env) if task.privileged_policy else {},
        height_map=height_map_block(cfg, env),
        held_joints_mode="welded" if robot.lock_held_joints else "servoed",
        action_latency_steps=[int(k) for k in task.randomization.action_latency_steps],
        reset=reset_block(cfg, env),
        success=success_protocol(cfg, env),
    )
    contract.validate()  # never export a contract the evaluator would refuse
    return contract


def command_block(cfg: TrainConfig, env: LeggedEnv) -> dict:
    """The contract's `command` block: {kind, params}, as the task's command term writes it (a
    tracker's carries its whole reference clip)."""
    return env.commands.contract()


def reset_block(cfg: TrainConfig, env: LeggedEnv) -> dict:
    """Training's randomisation of the default-pose reset (`LeggedEnv.default_reset_state`); {} when
    the command term resets the robot itself (a tracker starts on its reference)."""
    if type(env.commands).reset_state is not CommandTerm.reset_state:
        return {}
    return {
        "base_yaw_rad": [-math.pi, math.pi],
        "joint_pos_noise_rad": cfg.task.reset_joint_noise_rad,
        "base_vel_noise": cfg.task.reset_base_vel_noise,
    }


def success_protocol(cfg: TrainConfig, env: LeggedEnv) -> dict:
    """The `success` block of a velocity policy: the task's success ranges, else its training ones."""
    if env.commands.kind != "velocity":
        return {}
    ranges = cfg.task.success_command_ranges
    if ranges is None:
        ranges = {axis: p for axis, p in env.commands.contract()["params"].items() if axis in VELOCITY_AXES}
    if set(ranges) != set(VELOCITY_AXES):
        raise UserError(
            f"task.success_command_ranges has {sorted(ranges)}; it must give exactly {list(VELOCITY_AXES)}"
        )
    return success_block(ranges)


def height_map_block(cfg: TrainConfig, env: LeggedEnv) -> dict:
    """The elevation map's geometry, so an evaluator casts the same rays (`legged_rl/terms/height_map.py`);
    {} when the policy reads no map term. Training's map errors are not in it: the evaluator measures
    the map as it is."""
    if not set(MAP_TERMS) & {t.name for t in cfg.task.group_terms("policy")}:
        return {}
    m = cfg.task.height_map
    return {
        "points": env.height_map.points.tolist(),
        "shape": list(grid_shape(m.size_x_m, m.size_y_m, m.resolution_m)),
        "offset_m": m.offset_m,
        "ray_start_m": m.ray_start_m,
        "max_range_m": m.max_range_m,
        "fill_m": m.fill_m,
    }


def privileged_info(cfg: TrainConfig, env: LeggedEnv) -> dict:
    """What an evaluator needs to compute a teacher's privileged terms itself."""
    return {
        "foot_bodies": list(cfg.robot.foot_bodies),
        "contact_threshold_n": cfg.robot.contact_threshold_n,
        "height_scan_points": env.height_scan_points.tolist(),
        "height_scan_offset_m": cfg.task.height_scan.offset_m,
    }


def load_actor(cfg: TrainConfig, checkpoint: Path, env: LeggedEnv) -> MLPModel:
    """The deployed network of a run, as its algorithm exports it (PPO's or DreamWaq's actor, a
    distilled student)."""
    export = get_algorithm(cfg.algo.name).policy_export()
    role = export.role
    actor_cfg = export.model(cfg)
    actor_class = resolve_callable(actor_cfg.pop("class_name"))
    groups = {role: [policy_group(cfg)]}
    actor = actor_class(env.get_observations(), groups, role, env.num_actions, **actor_cfg)
    state = load_checkpoint(checkpoint)
    try:
        actor.load_state_dict(state[f"{role}_state_dict"])
    except Exception as err:
        raise UserError(
            f"checkpoint {checkpoint} is corrupt or does not fit the run's config: {one_line(err)}"
        ) from err
    return actor.eval()


def export_run(run_dir: Path, out: Path | None = None, checkpoint: Path | None = None) -> Path:
    """Write `<run_dir>/policy.onnx` (or `out`) and check it against torch; returns the path."""
    cfg = load_run_config(run_dir)
    check_writable(Path(out) if out is not None else run_dir / "policy.onnx")
    exporter = get_algorithm(cfg.algo.name).run_exporter()
    if exporter is not None:  # an algorithm with an export of its own (FB)
        if checkpoint is not None:
            raise UserError(f"algo={cfg.algo.name} exports the run's latest checkpoint; no other")
        return exporter(run_dir, out)
    checkpoint = checkpoint or latest_checkpoint(run_dir)
    env = make_env(cfg, num_envs=1)
    actor = load_actor(cfg, checkpoint, env)
    contract = build_contract(cfg, env)
    out = out or run_dir / "policy.onnx"
    export_policy(actor, contract, out)
    return out


def check_writable(out: Path) -> None:
    """Refuse, before the export's work, an output that cannot be written: a folder where the file
    goes, or a folder that takes no new file (read-only, full). `--out new/dir/policy.onnx` makes
    its folder."""
    if out.is_dir():
        raise UserError(f"{out} is a folder; give the .onnx file's path")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        partial_path(out).touch()
        partial_path(out).unlink()
    except OSError as err:
        raise UserError(f"cannot write {out}: {err.strerror}") from None


def export_policy(actor: MLPModel, contract: Contract, out: Path) -> None:
    graph = actor.as_onnx(verbose=False).eval()
    # A graph with memory (PIE's GRU) says so; the contract records it for the evaluator.
    state = dict(getattr(graph, "recurrent_state", {}))
    # ...and so does one with outputs for people to look at (the attention actor's map weights).
    diagnostics = dict(getattr(graph, "diagnostics", {}))
    contract = replace(contract, recurrent_state=state, diagnostics=diagnostics)
    contract.validate()
    output_names = list(getattr(graph, "output_names", ["actions"]))
    expected = ["actions", "estimate"] if contract.estimates else ["actions"]
    expected += list(diagnostics.values()) + ([state["output"]] if state else [])
    if output_names != expected:
        raise RuntimeError(f"policy graph outputs {output_names}; the contract promises {expected}")
    inputs = {"obs": contract.obs_dim, **({state["input"]: state["size"]} if state else {})}
    os.replace(stage_onnx(graph, inputs, output_names, out, contract.to_metadata()), out)


def stage_onnx(
    graph: torch.nn.Module,
    inputs: dict[str, int],
    outputs: list[str],
    out: Path,
    metadata: dict | None = None,
) -> Path:
    """Export `graph` (inputs by name and width, one dynamic batch axis shared by all) with
    `metadata` as its metadata_props, check it and onnxruntime against torch, and return the checked
    file: `out`'s partial path, for the caller to rename onto `out` (a failed export replaces
    nothing)."""
    tmp = partial_path(out)
    try:
        _export_checked(graph, inputs, outputs, out, tmp, metadata)
    except BaseException:  # a full disk, a failed check, Ctrl-C: no partial file left behind
        tmp.unlink(missing_ok=True)
        raise
    return tmp


def _export_checked(
    graph: torch.nn.Module, inputs: dict[str, int], outputs: list[str], out: Path, tmp: Path, metadata
) -> None:
    batch = torch.export.Dim("batch")
    with warnings.catch_warnings():
        # torch 2.13's exporter warns about its own internal pytree API; nothing for users to act on,
        warnings.simplefilter("ignore", FutureWarning)
        # ...that inputs share one batch axis, which is what it is told,
        warnings.filterwarnings("ignore", message="# The axis name", category=UserWarning)
        # ...that nn.GRU's flat weights are set while it traces (PIE's GRU; the parity check below
        # holds the graph to torch's),
        warnings.filterwarnings("ignore", message="The tensor attributes self.gru._flat_weights")
        # ...and logs that torchvision ops are absent, which a policy MLP never uses.
        logging.getLogger("torch.onnx._internal.exporter._registration").setLevel(logging.ERROR)
        torch.onnx.export(
            graph,
            tuple(torch.zeros(2, width) for width in inputs.values()),
            str(tmp),
            input_names=list(inputs),
            output_names=outputs,
            dynamic_shapes=tuple({0: batch} for _ in inputs),
            external_data=False,
            dynamo=True,
            verbose=False,
        )
    model = onnx.load(str(tmp))
    strip_stack_traces(model)
    if metadata:
        onnx.helper.set_model_props(model, metadata)
    onnx.checker.check_model(model)
    onnx.save(model, str(tmp))
    error = parity_error(graph, tmp, inputs)
    if error >= PARITY_TOLERANCE:
        raise RuntimeError(f"ONNX {out.name} differs from torch by {error:.2e} (>= {PARITY_TOLERANCE})")


STACK_TRACE_KEY = "pkg.torch.onnx.stack_trace"
"""Per-node metadata torch's exporter writes: the Python stack of the op, naming the exporting
machine's absolute paths (its venv, its home). A shared policy file should not carry them."""


def strip_stack_traces(model: onnx.ModelProto) -> None:
    """Remove the exporter's stack traces from every node (functions' and subgraphs' too), in place;
    the computation is untouched."""
    graphs = [model.graph, *model.functions]
    while graphs:
        graph = graphs.pop()
        for node in graph.node:
            kept = [p for p in node.metadata_props if p.key != STACK_TRACE_KEY]
            del node.metadata_props[:]
            node.metadata_props.extend(kept)
            for attribute in node.attribute:  # If/Loop/Scan bodies
                graphs.extend([attribute.g] if attribute.HasField("g") else [])
                graphs.extend(attribute.graphs)


def parity_error(
    graph: torch.nn.Module, onnx_path: Path, inputs: dict[str, int], n: int = 256, seed: int = 0
) -> float:
    """Max |onnxruntime - torch| over every output, on random inputs wider than the training range
    (an input named `z` on the sphere of radius sqrt(d), as FB's z's are), relative to the output's
    size where it exceeds 1: far outside the training range (a flat-ground height scan has a tiny
    std) outputs grow, and float32 rounding with them."""
    rng = np.random.default_rng(seed)
    feed = {name: rng.normal(scale=3.0, size=(n, width)).astype(np.float32) for name, width in inputs.items()}
    if "z" in feed:
        z = feed["z"]
        feed["z"] = (z * math.sqrt(z.shape[-1]) / np.linalg.norm(z, axis=-1, keepdims=True)).astype(
            np.float32
        )
    session = ort.InferenceSession(str(onnx_path), providers=["CPUExecutionProvider"])
    ort_outs = session.run(None, feed)
    with torch.no_grad():
        torch_outs = graph(*(torch.from_numpy(x) for x in feed.values()))
    if isinstance(torch_outs, torch.Tensor):
        torch_outs = (torch_outs,)
    return max(
        float(np.abs(o - t.numpy()).max() / max(1.0, np.abs(t.numpy()).max()))
        for o, t in zip(ort_outs, torch_outs, strict=True)
    )


def read_metadata(onnx_path: Path) -> dict[str, str]:
    session = ort.InferenceSession(str(onnx_path), providers=["CPUExecutionProvider"])
    return dict(session.get_modelmeta().custom_metadata_map)
