"""MJX backend physics throughput alone (no env, observation or reward work), on any JAX device.

Used for the GPU figure in docs/benchmarks.md, where the torch-side env does not run: it times
`MjxBackend.step(decimation)` with zero-order-hold controls at the default pose, after compile.

    python scripts/bench_mjx_backend.py --robot configs/robot/tiny_quad.yaml --num-envs 1024 4096
    python scripts/bench_mjx_backend.py --robot configs/robot/g1_feet.yaml --mjcf PATH/scene.xml
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import jax
import numpy as np
import yaml

from legged_rl.sim.mjx import MjxBackend
from legged_rl.sim.model import apply_pd_gains, build_model, map_joints, resolve_asset, root_joint_adr


def measure(robot: dict, mjcf: Path, num_envs: int, seconds: float) -> dict:
    model = build_model(mjcf)
    model.opt.timestep = robot["sim_dt_s"]
    joints = map_joints(model, robot["joint_names"])
    apply_pd_gains(model, joints, *(np.array(robot[k], dtype=float) for k in ("kp", "kd", "torque_limit")))
    root_q, _ = root_joint_adr(model)
    qpos = model.qpos0.copy()
    qpos[root_q + 2] = robot["init_base_height_m"]
    qpos[joints.qpos_adr] = robot["default_joint_pos"]
    backend = MjxBackend(model, num_envs)
    backend.reset_to(np.arange(num_envs), np.tile(qpos, (num_envs, 1)), np.zeros((num_envs, model.nv)))
    ctrl = np.zeros((num_envs, model.nu))
    ctrl[:, joints.actuator_ids] = robot["default_joint_pos"]
    backend.set_ctrl(ctrl)
    substeps = robot["decimation"]
    backend.step(substeps)  # compile
    backend.qpos.block_until_ready()
    calls, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        backend.step(substeps)
        calls += 1
    backend.qpos.block_until_ready()
    elapsed = time.perf_counter() - start
    return {
        "robot": robot["name"],
        "num_envs": num_envs,
        "device": str(jax.devices()[0].device_kind),
        "mjx_backend_physics_sps": calls * substeps * num_envs / elapsed,
        "compile_s": backend.compile_time_s,
        "x64": bool(jax.config.jax_enable_x64),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", required=True, help="robot config yaml (configs/robot/*.yaml)")
    parser.add_argument("--mjcf", help="MJCF path (default: the config's own)")
    parser.add_argument("--num-envs", type=int, nargs="+", default=[1024, 4096])
    parser.add_argument("--seconds", type=float, default=5.0)
    args = parser.parse_args()
    robot = yaml.safe_load(Path(args.robot).read_text())
    mjcf = Path(args.mjcf) if args.mjcf else resolve_asset(robot["mjcf"])
    for n in args.num_envs:
        print(json.dumps(measure(robot, mjcf, n, args.seconds)), flush=True)


if __name__ == "__main__":
    main()
