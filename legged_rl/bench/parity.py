"""Native vs MJX parity: the same task, state and action sequence on both backends.

Run as `python -m legged_rl.bench.parity --task velocity_flat_tiny_quad [--x64]`; x64 must be chosen
before JAX makes its first array, which is why this is a script (and tests run it in a subprocess).
"""

from __future__ import annotations

import argparse
import json

import torch

from legged_rl.compose import compose_config
from legged_rl.train import make_env


def parity_errors(
    task: str,
    x64: bool,
    control_steps: int = 20,
    num_envs: int = 4,
    seed: int = 0,
    action_amplitude: float = 0.2,
) -> list[float]:
    """Max |qpos_native - qpos_mjx| over envs after each control step."""
    # Start at rest in the default pose (no reset noise): the comparison is about the physics.
    common = [f"task={task}", f"num_envs={num_envs}", f"seed={seed}", "progress=false"]
    common += ["task.reset_joint_noise_rad=0.0", "task.reset_base_vel_noise=0.0"]
    native = make_env(compose_config([*common, "backend=native"]))
    mjx = make_env(compose_config([*common, "backend=mjx", f"backend.x64={str(x64).lower()}"]))
    start_tolerance = 0.0 if x64 else 1e-6  # float32 MJX holds the start state rounded
    if float((native.qpos - mjx.qpos).abs().max()) > start_tolerance:
        raise RuntimeError("the two backends did not start from the same state")
    # Smooth 1 Hz joint-target oscillations with seeded phases: PD targets near the default pose.
    phase = (
        2 * torch.pi * torch.rand(num_envs, native.num_actions, generator=torch.Generator().manual_seed(seed))
    )
    errors = []
    for k in range(control_steps):
        action = action_amplitude * torch.sin(2 * torch.pi * k * native.control_dt_s + phase)
        _, _, done_native, _ = native.step(action)
        _, _, done_mjx, _ = mjx.step(action)
        if done_native.any() or done_mjx.any():
            raise RuntimeError("an env terminated during the parity window; shorten it")
        errors.append(float((native.qpos - mjx.qpos).abs().max()))
    return errors


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="velocity_flat_tiny_quad")
    parser.add_argument("--x64", action="store_true", help="MJX in float64 (default: float32)")
    parser.add_argument("--steps", type=int, default=20)
    args = parser.parse_args()
    if args.x64:
        from legged_rl.sim.mjx import enable_x64

        enable_x64()
    errors = parity_errors(args.task, args.x64, args.steps)
    print(json.dumps({"task": args.task, "x64": args.x64, "max_abs_qpos_error": errors}))


if __name__ == "__main__":
    main()
