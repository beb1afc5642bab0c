"""The native (`mujoco.batch`) backend: bitwise equal to plain mj_step, live numpy views, reproducible."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from legged_rl.config import REPO_ROOT
from legged_rl.sim.model import build_model
from legged_rl.sim.native import NativeBackend

TINY_QUAD = REPO_ROOT / "assets/robots/tiny_quad/tiny_quad.xml"
NUM_ENVS = 6
SUBSTEPS = 4
CONTROL_STEPS = 25
INTEGRATION = mujoco.mjtState.mjSTATE_INTEGRATION


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return build_model(TINY_QUAD)


def _scenario(model: mujoco.MjModel, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Per-env joint perturbations (NUM_ENVS, 8) and ctrl sequences (CONTROL_STEPS, NUM_ENVS, nu)."""
    rng = np.random.default_rng(seed)
    joint_offsets = rng.uniform(-0.3, 0.3, size=(NUM_ENVS, model.nq - 7))
    ctrl = model.key_ctrl[0] + rng.uniform(-0.4, 0.4, size=(CONTROL_STEPS, NUM_ENVS, model.nu))
    return joint_offsets, ctrl


def _make_backend(model: mujoco.MjModel, joint_offsets: np.ndarray, num_threads: int = 2) -> NativeBackend:
    backend = NativeBackend(model, NUM_ENVS, num_threads=num_threads)
    backend.reset(np.arange(NUM_ENVS), keyframe=0)
    backend.qpos[:, 7:] += joint_offsets
    backend.qvel[:, :3] = np.linspace(-0.2, 0.2, NUM_ENVS)[:, None]  # different base velocities too
    return backend


def _integration_state(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    state = np.empty(mujoco.mj_stateSize(model, INTEGRATION))
    mujoco.mj_getState(model, data, state, INTEGRATION)
    return state


def test_bitwise_equal_to_plain_mj_step(model: mujoco.MjModel) -> None:
    joint_offsets, ctrl = _scenario(model)
    backend = _make_backend(model, joint_offsets)
    warmstart = backend.batch.bind("qacc_warmstart")
    assert backend.state.shape == (NUM_ENVS, mujoco.mj_stateSize(model, INTEGRATION))

    # Reference: one MjData per env, starting from the env's full integration state (time, qpos,
    # qvel, act, qacc_warmstart, ctrl, applied forces, ...), stepped with plain mj_step.
    refs = []
    for i in range(NUM_ENVS):
        data = mujoco.MjData(model)
        mujoco.mj_setState(model, data, backend.state[i], INTEGRATION)
        refs.append(data)
    assert len({backend.qpos[i, 7:].tobytes() for i in range(NUM_ENVS)}) == NUM_ENVS, "envs must differ"

    for t in range(CONTROL_STEPS):
        backend.ctrl[:] = ctrl[t]
        backend.step(nstep=SUBSTEPS)
        for i, data in enumerate(refs):
            data.ctrl[:] = ctrl[t, i]
            for _ in range(SUBSTEPS):
                mujoco.mj_step(model, data)

    for i, data in enumerate(refs):
        assert np.array_equal(backend.qpos[i], data.qpos), f"env {i} qpos"
        assert np.array_equal(backend.qvel[i], data.qvel), f"env {i} qvel"
        assert np.array_equal(warmstart[i], data.qacc_warmstart), f"env {i} qacc_warmstart"
        assert np.array_equal(backend.state[i], _integration_state(model, data)), f"env {i} state"
    assert data.time == pytest.approx(CONTROL_STEPS * SUBSTEPS * model.opt.timestep)
    # The robots really moved (so equality is not trivially about resting states).
    assert not np.allclose(backend.qpos[:, 7:], model.key_qpos[0, 7:] + joint_offsets, atol=1e-3)


def test_views_are_live_and_zero_copy(model: mujoco.MjModel) -> None:
    backend = NativeBackend(model, 2, num_threads=1)
    backend.reset(np.arange(2), keyframe=0)
    qpos_view, ctrl_view = backend.qpos, backend.ctrl
    start = backend.state[0].copy()
    before = qpos_view.copy()

    # Write different targets through the ctrl view, in place; the next step must use them.
    target = model.key_ctrl[0] + np.array([0.5, -0.3, 0.5, -0.3, -0.4, 0.3, -0.4, 0.3])
    ctrl_view[0] = target
    ctrl_view[1] = model.key_ctrl[0]
    backend.step(nstep=SUBSTEPS)

    assert not np.array_equal(qpos_view, before), "the qpos view held before stepping must update in place"
    assert np.array_equal(backend.batch.bind("qpos"), qpos_view)
    assert not np.allclose(backend.qpos[0], backend.qpos[1]), "env 0's ctrl write had no effect"

    ref = mujoco.MjData(model)
    mujoco.mj_setState(model, ref, start, INTEGRATION)
    ref.ctrl[:] = target
    for _ in range(SUBSTEPS):
        mujoco.mj_step(model, ref)
    assert np.array_equal(backend.qpos[0], ref.qpos)
    assert np.array_equal(backend.qvel[0], ref.qvel)

    # Writing the qpos view sets the state the next step starts from.
    backend.qpos[1, 2] += 0.05
    assert backend.batch.bind("qpos")[1, 2] == backend.qpos[1, 2]
    assert backend.state[1, 1 + 2] == backend.qpos[1, 2]  # state = [time, qpos, ...]


@pytest.mark.parametrize("threads_b", [2, 3])
def test_run_to_run_determinism(model: mujoco.MjModel, threads_b: int) -> None:
    joint_offsets, ctrl = _scenario(model, seed=1)
    a = _make_backend(model, joint_offsets, num_threads=2)
    b = _make_backend(model, joint_offsets, num_threads=threads_b)
    assert np.array_equal(a.state, b.state)
    for t in range(CONTROL_STEPS):
        a.ctrl[:] = ctrl[t]
        b.ctrl[:] = ctrl[t]
        a.step(nstep=SUBSTEPS)
        b.step(nstep=SUBSTEPS)
    assert np.array_equal(a.state, b.state)
    assert np.array_equal(a.actuator_force, b.actuator_force)
    assert np.array_equal(a.sensordata, b.sensordata)


def test_expanded_model_fields_change_physics_per_env(model: mujoco.MjModel) -> None:
    """expand() gives each env its own model values (domain randomisation without model copies)."""
    backend = NativeBackend(model, 3, num_threads=2)
    backend.reset(np.arange(3), keyframe=0)
    torso = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "base")
    mass = backend.expand("body_mass")
    assert mass.shape == (3, model.nbody)
    mass[1, torso] *= 3.0  # env 1 carries a much heavier torso; envs 0 and 2 stay identical
    backend.ctrl[:] = model.key_ctrl[0]
    for _ in range(50):
        backend.step(4)
    heights = backend.qpos[:, 2].copy()
    assert heights[0] == heights[2]
    assert heights[1] < heights[0] - 1e-3, heights  # the heavy one sags under the same PD gains
