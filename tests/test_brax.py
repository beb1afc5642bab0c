"""brax interop: our velocity task as a `brax.envs.Env` over MJX, trained by brax's own PPO.

Runs in a subprocess: JAX's settings are process-wide, and brax compiles its whole training step.
"""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import pytest

# Every test here trains or starts a process: `make test-fast` skips them.
pytestmark = pytest.mark.slow

# A fixed forward command makes the learning signal clear in a short run.
FORWARD = [
    "task.commands.lin_vel_x=[0.5,0.5]",
    "task.commands.lin_vel_y=[0,0]",
    "task.commands.ang_vel_yaw=[0,0]",
    "task.commands.standing_fraction=0",
]


def test_brax_ppo_trains_the_small_robot() -> None:
    code = textwrap.dedent(
        f"""
        import json
        from legged_rl.envs.brax_adapter import train_with_brax_ppo
        _, curve = train_with_brax_ppo({FORWARD!r}, num_timesteps=40_960, seed=0)
        print(json.dumps(curve))
        """
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=900)
    assert result.returncode == 0, result.stderr[-3000:]
    curve = json.loads(result.stdout.strip().splitlines()[-1])
    (first_step, first), (last_step, last) = curve[0], curve[-1]
    assert first_step == 0 and last_step >= 40_960
    # Measured with seed 0: 1.34 -> 2.71 (reward summed over 100-step eval episodes).
    assert last > first + 0.8, curve


def test_jax_terms_equal_the_torch_terms_on_the_same_state() -> None:
    code = textwrap.dedent(
        """
        import json
        import jax.numpy as jnp
        import numpy as np
        import torch
        from mujoco import mjx
        from legged_rl.compose import compose_config
        from legged_rl.envs import observations as obs_terms
        from legged_rl.envs.brax_adapter import _REWARDS, BraxVelocityEnv
        from legged_rl.train import make_env

        overrides = ["task.reset_joint_noise_rad=0.2", "task.reset_base_vel_noise=0.5"]
        cfg = compose_config(overrides)
        env = make_env(cfg, num_envs=1)
        env.add_noise = False
        gen = torch.Generator().manual_seed(0)
        for _ in range(10):
            env.step(torch.rand(1, env.num_actions, generator=gen) * 2 - 1)
        action = torch.rand(1, env.num_actions, generator=gen) * 2 - 1
        prev_vel = env.joint_vel.clone()
        env.step(action)  # the torch env's terms now describe this step

        benv = BraxVelocityEnv(cfg)
        data = mjx.make_data(benv._mx).replace(
            qpos=jnp.asarray(env.qpos[0].numpy(), dtype=jnp.float32),
            qvel=jnp.asarray(env.qvel[0].numpy(), dtype=jnp.float32),
        )
        data = mjx.forward(benv._mx, data)
        info = {
            "command": jnp.asarray(env.commands.command[0].numpy(), dtype=jnp.float32),
            "last_action": jnp.asarray(env.last_action[0].numpy(), dtype=jnp.float32),
            "prev_joint_vel": jnp.asarray(prev_vel[0].numpy(), dtype=jnp.float32),
            "feet_air_time": jnp.zeros(len(cfg.robot.foot_bodies)),
        }
        jax_obs = np.asarray(benv._observe(data, info))
        torch_obs = env.observe_group("policy")[0].numpy()
        terms = {}
        a = jnp.asarray(action[0].numpy())
        for name in ("track_lin_vel_xy", "track_ang_vel_z", "lin_vel_z", "ang_vel_xy", "flat_orientation",
                     "joint_acc"):
            jax_value = float(_REWARDS[name](benv, data, info, a, jnp.array(False))[0])
            terms[name] = [jax_value, float(env.reward_terms[name](env)[0])]
        print(json.dumps({"obs": np.abs(jax_obs - torch_obs).max().item(), "terms": terms}))
        """
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr[-3000:]
    out = json.loads(result.stdout.strip().splitlines()[-1])
    assert out["obs"] < 1e-4, out  # float32 JAX against float64 torch
    for name, (jax_value, torch_value) in out["terms"].items():
        assert abs(jax_value - torch_value) <= 1e-4 * max(1.0, abs(torch_value)), (
            name,
            jax_value,
            torch_value,
        )
