"""Raw physics cost of a training model under other MuJoCo solver options: env steps/s of the
task's compiled model on `mujoco.batch` (controls at the default pose plus small noise), one row per
option change, all in one process one after another.

    python scripts/bench_physics_options.py task=velocity_flat_g1_legs [num_envs=1024] [--seconds 3]

What it does not say: whether a cheaper option still gives a policy that passes sim2sim. The
training models already run reduced solvers (docs/benchmarks.md, issue 22).
"""

from __future__ import annotations

import argparse
import copy
import time
from collections.abc import Callable

import mujoco
import numpy as np
from mujoco.batch import Batch

from legged_rl.compose import compose_config
from legged_rl.train import make_env


def _set(**fields: int) -> Callable[[mujoco.MjModel], None]:
    def edit(model: mujoco.MjModel) -> None:
        for name, value in fields.items():
            setattr(model.opt, name, value)

    return edit


VARIANTS: dict[str, Callable[[mujoco.MjModel], None]] = {
    "as trained": lambda model: None,
    "iterations 2, ls 4": _set(iterations=2, ls_iterations=4),
    "iterations 10, ls 10": _set(iterations=10, ls_iterations=10),
    "elliptic cone": _set(cone=int(mujoco.mjtCone.mjCONE_ELLIPTIC)),
    "dense Jacobian": _set(jacobian=int(mujoco.mjtJacobian.mjJAC_DENSE)),
    "sparse Jacobian": _set(jacobian=int(mujoco.mjtJacobian.mjJAC_SPARSE)),
    "CG solver": _set(solver=int(mujoco.mjtSolver.mjSOL_CG)),
    "Euler integrator": _set(integrator=int(mujoco.mjtIntegrator.mjINT_EULER)),
}


def env_steps_per_s(env, model: mujoco.MjModel, seconds: float) -> float:
    n, substeps = env.num_envs, env.robot_cfg.decimation
    batch = Batch(model, n, nthread=2)
    batch.bind("qpos")[:] = env.qpos.numpy()
    batch.bind("qvel")[:] = env.qvel.numpy()
    ctrl = batch.bind("ctrl")
    rng = np.random.default_rng(0)
    default = np.zeros((n, model.nu))
    default[:, env.joints.actuator_ids] = env.default_joint_pos.numpy()
    noise = np.zeros_like(default)
    batch.forward()

    def step() -> None:
        noise[:, env.joints.actuator_ids] = 0.05 * rng.standard_normal((n, len(env.joints.actuator_ids)))
        ctrl[:] = default + noise
        batch.step(nstep=substeps)

    for _ in range(10):
        step()
    calls, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        step()
        calls += 1
    return calls * n / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("overrides", nargs="*")
    parser.add_argument("--seconds", type=float, default=3.0)
    args = parser.parse_args()
    env = make_env(compose_config([*args.overrides, "progress=false"]))
    o = env.model.opt
    print(
        f"{env.cfg.task.name}: {env.num_envs} envs, dt {o.timestep} x {env.robot_cfg.decimation},"
        f" solver {o.solver} iterations {o.iterations} ls {o.ls_iterations} cone {o.cone}"
        f" jacobian {o.jacobian} integrator {o.integrator}"
    )
    for name, edit in VARIANTS.items():
        model = copy.deepcopy(env.model)
        edit(model)
        print(f"{name:22s} {env_steps_per_s(env, model, args.seconds) / 1e3:7.1f}k env steps/s", flush=True)


if __name__ == "__main__":
    main()
