"""Domain randomisation: each knob changes the simulated physics measurably, per env, on both backends."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from conftest import small_config

from legged_rl.config import RandomizationConfig
from legged_rl.envs.randomization import ActionDelay
from legged_rl.train import make_env

QUIET = [
    "task=velocity_flat_quadruped",
    "task.reset_joint_noise_rad=0",
    "task.reset_base_vel_noise=0",
    # Everything off; each test turns one knob on.
    "task.randomization.friction=[1,1]",
    "task.randomization.added_base_mass_kg=[0,0]",
    "task.randomization.base_com_offset_m=0",
    "task.randomization.kp_scale=[1,1]",
    "task.randomization.kd_scale=[1,1]",
    "task.randomization.joint_damping_scale=[1,1]",
    "task.randomization.armature_scale=[1,1]",
    "task.randomization.action_latency_steps=[0,0]",
    "task.randomization.push_interval_s=0",
]

KNOBS = {
    "friction": "task.randomization.friction=[0.2,1.5]",
    "added_mass": "task.randomization.added_base_mass_kg=[-1,3]",
    "com_offset": "task.randomization.base_com_offset_m=0.05",
    "kp": "task.randomization.kp_scale=[0.5,1.5]",
    "kd": "task.randomization.kd_scale=[0.2,3]",
    "damping": "task.randomization.joint_damping_scale=[0.2,10]",
    "armature": "task.randomization.armature_scale=[0.2,5]",
    "latency": "task.randomization.action_latency_steps=[0,2]",
    "pushes": "task.randomization.push_interval_s=0.2",
}


def _spread(*overrides: str, backend: str = "native", steps: int = 25) -> float:
    """Largest qpos difference from env 0 after the same start and gait-like actions in every env."""
    cfg = small_config(*QUIET, *overrides, f"backend={backend}")
    env = make_env(cfg, num_envs=6)
    env.add_noise = False
    # The reset draws a heading per env, and pyramidal friction cones are not yaw-invariant: start
    # every env from env 0's state.
    ids = np.arange(env.num_envs)
    env.backend.reset_to(ids, np.repeat(env.qpos[:1].numpy(), 6, 0), np.zeros((6, env.model.nv)))
    env.views.refresh(force=True)
    for k in range(steps):
        phase = torch.tensor([np.sin(0.5 * k), np.cos(0.5 * k)] * (env.num_actions // 2))
        env.step(0.8 * phase.float().expand(env.num_envs, -1))
    qpos = env.qpos.clone()
    return float((qpos - qpos[:1]).abs().max())


def test_without_randomisation_all_envs_stay_identical() -> None:
    assert _spread() == 0.0


@pytest.mark.parametrize("knob", sorted(KNOBS))
def test_each_knob_changes_the_physics(knob: str) -> None:
    # Identical envs and actions: only the randomised parameter can make the envs drift apart.
    assert _spread(KNOBS[knob]) > 1e-4


@pytest.mark.slow
def test_model_randomisation_reaches_mjx() -> None:
    assert _spread(backend="mjx", steps=6) < 1e-9
    assert _spread(KNOBS["added_mass"], KNOBS["friction"], KNOBS["kp"], backend="mjx", steps=6) > 1e-4


def test_drawn_values_are_the_privileged_observations() -> None:
    env = make_env(small_config(*QUIET, KNOBS["friction"], KNOBS["added_mass"]), num_envs=6)
    friction = env.physics_params["friction_scale"][:, 0]
    assert ((friction >= 0.2) & (friction <= 1.5)).all() and friction.std() > 0.05
    geom_friction = env.backend.expand("geom_friction")[:, :, 0]
    np.testing.assert_allclose(geom_friction, env.model.geom_friction[:, 0] * friction[:, None].numpy())
    base_mass = env.backend.expand("body_mass")[:, env.base_body]
    added = env.physics_params["added_mass_kg"][:, 0].numpy()
    np.testing.assert_allclose(base_mass, env.model.body_mass[env.base_body] + added)


def test_action_delay_returns_the_action_from_k_steps_ago_and_forgets_on_reset() -> None:
    cfg = RandomizationConfig(action_latency_steps=[2, 2])
    delay = ActionDelay(cfg, num_envs=2, num_actions=1, generator=torch.Generator().manual_seed(0))
    delay.reset(torch.arange(2))
    seen = [delay(torch.full((2, 1), float(k)))[0, 0].item() for k in range(1, 5)]
    assert seen == [0.0, 0.0, 1.0, 2.0]  # two steps late; nothing before the first action
    delay.reset(torch.tensor([1]))
    out = delay(torch.full((2, 1), 5.0))
    assert out[0, 0].item() == 3.0 and out[1, 0].item() == 0.0  # env 1 sees no stale action
