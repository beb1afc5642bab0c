"""The MJX backend: same tasks as native, physics parity, sharding, and rsl-rl PPO on it.

JAX's float64 switch and its host device count are process-wide and must be set before JAX starts,
so these checks run in subprocesses.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

# Every test here trains or starts a process: `make test-fast` skips them.
pytestmark = pytest.mark.slow

PARITY_TARGET = 5e-3  # max |qpos| error over 20 control steps, float64 (issue #3)


def _python(code_or_args: list[str], env: dict | None = None, timeout: int = 600) -> str:
    result = subprocess.run(
        [sys.executable, *code_or_args],
        capture_output=True,
        text=True,
        timeout=timeout,
        env={**os.environ, **(env or {})},
    )
    assert result.returncode == 0, result.stderr[-3000:]
    return result.stdout


@pytest.mark.parametrize("task", ["velocity_flat_tiny_quad", "velocity_flat_g1"])
def test_native_and_mjx_agree_in_float64(task: str) -> None:
    out = _python(["-m", "legged_rl.bench.parity", "--task", task, "--x64", "--steps", "20"])
    errors = json.loads(out.strip().splitlines()[-1])["max_abs_qpos_error"]
    assert len(errors) == 20
    assert max(errors) < PARITY_TARGET, errors
    assert max(errors) > 0.0, "identical to the bit would mean MJX was not actually used"


def test_sharded_over_two_devices_equals_one_device() -> None:
    code = textwrap.dedent(
        """
        import jax
        jax.config.update("jax_enable_x64", True)
        import numpy as np
        from legged_rl.config import REPO_ROOT
        from legged_rl.sim.model import build_model
        from legged_rl.sim.mjx import MjxBackend

        assert len(jax.devices()) == 2
        model = build_model(REPO_ROOT / "assets/robots/tiny_quad/tiny_quad.xml")
        rng = np.random.default_rng(0)
        n = 8
        qpos = np.tile(model.key_qpos[0], (n, 1))
        qpos[:, 7:] += rng.uniform(-0.1, 0.1, (n, 8))  # a different start per env
        ctrls = model.key_ctrl[0] + rng.uniform(-0.3, 0.3, (10, n, 8))

        def run(num_devices):  # qpos after the first and the tenth control step; one compile each
            b = MjxBackend(model, n, num_devices=num_devices)
            b.reset_to(np.arange(n), qpos, np.zeros((n, model.nv)))
            after = []
            for c in ctrls:
                b.set_ctrl(c)
                b.step(4)
                after.append(np.asarray(b.qpos))
            return after[0], after[-1], len(b.qpos.sharding.device_set)

        one, one10, d1 = run(1)
        two, two10, d2 = run(2)
        print(d1, d2, float(np.abs(one - two).max()), float(np.abs(one10 - two10).max()),
              float(np.abs(one10 - qpos).max()))
        """
    )
    out = _python(["-c", code], env={"XLA_FLAGS": "--xla_force_host_platform_device_count=2"})
    d1, d2, diff_1, diff_10, moved = out.strip().splitlines()[-1].split()
    assert (d1, d2) == ("1", "2"), "the second run was not actually sharded"
    assert float(moved) > 1e-3, "the robots did not move"
    # One control step: the same to the last bits (XLA's partitioned program may round differently;
    # measured <= 2.2e-16). Over 10 steps a contact switching at the threshold can amplify one ulp
    # to ~1e-5 in a single env (measured 1.2e-5): bounded, but not bitwise.
    assert float(diff_1) <= 1e-12, diff_1
    assert float(diff_10) < 1e-4, diff_10


def test_rsl_rl_ppo_trains_on_mjx_backend(tmp_path: Path) -> None:
    run = tmp_path / "mjx_run"
    out = _python(
        [
            "-m",
            "legged_rl.cli",
            "train",
            "backend=mjx",
            "num_envs=32",
            "max_iterations=3",
            "algo.num_steps_per_env=8",
            "progress=false",
            f"run_dir={run}",
        ]
    )
    assert f"run: {run}" in out
    assert (run / "model_2.pt").is_file()
    from legged_rl.logging.mcap_log import read_run_scalars, run_segments

    curves = read_run_scalars(run_segments(run))
    assert [s for s, _ in curves["Loss/surrogate"]] == [0, 1, 2]
    assert curves["Perf/mjx_compile_s"][0][1] > 0.0


@pytest.mark.slow  # four MJX compiles: about a minute on an idle 2-core machine
def test_cpu_chunks_step_the_same_physics_as_one_batch() -> None:
    # The chunked programs (the CPU deadlock workaround) must be the same physics: 12 envs in 3
    # chunks of 4 against one batch of 12, with a per-env model field and a reset of some envs.
    code = textwrap.dedent(
        """
        import jax
        jax.config.update("jax_enable_x64", True)
        import numpy as np
        from legged_rl.config import REPO_ROOT
        from legged_rl.sim import mjx as mjx_backend
        from legged_rl.sim.model import build_model

        counts = (64, 128, 256, 1000, 1024, 257)
        assert [mjx_backend.num_chunks(n, 128) for n in counts] == [1, 1, 2, 8, 8, 257]
        model = build_model(REPO_ROOT / "assets/robots/tiny_quad/tiny_quad.xml")
        rng = np.random.default_rng(0)
        n = 12
        qpos = np.tile(model.key_qpos[0], (n, 1))
        qpos[:, 7:] += rng.uniform(-0.1, 0.1, (n, 8))
        ctrls = model.key_ctrl[0] + rng.uniform(-0.3, 0.3, (6, n, 8))
        friction = rng.uniform(0.3, 1.2, n)

        def run(chunk):
            mjx_backend.CPU_CHUNK_ENVS = chunk
            b = mjx_backend.MjxBackend(model, n)
            b.expand("geom_friction")[:, :, 0] = friction[:, None]
            b.reset_to(np.arange(n), qpos, np.zeros((n, model.nv)))
            for k, c in enumerate(ctrls):
                b.set_ctrl(c)
                b.step(4)
                if k == 2:
                    b.reset_to(np.array([1, 5, 10]), qpos[[1, 5, 10]], np.zeros((3, model.nv)))
            return b.num_chunks, np.asarray(b.qpos)

        chunks, chunked = run(4)
        whole_chunks, whole = run(128)
        print(chunks, whole_chunks, float(np.abs(chunked - whole).max()), float(np.abs(whole - qpos).max()))
        """
    )
    chunks, whole_chunks, diff, moved = _python(["-c", code]).strip().splitlines()[-1].split()
    assert (chunks, whole_chunks) == ("3", "1")
    assert float(moved) > 1e-3, "the robots did not move"
    assert float(diff) <= 1e-12, diff  # the same per-env arithmetic, only batched differently
