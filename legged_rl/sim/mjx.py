"""The MJX backend: the same batched-simulation interface over `mujoco.mjx` under jit(vmap(...)).

All substeps of a control step run in one `jax.lax.scan`; one compile per run (timed, reported as
`compile_time_s`). Envs can be sharded over several JAX devices along the batch axis. On a CPU
this is the slow path (see docs/benchmarks.md); it is what carries a task to accelerators.

On a CPU the envs are stepped in sequential chunks of at most CPU_CHUNK_ENVS (a `lax.map` over
vmaps), which works around a deadlock of jaxlib 0.10.2: its batched LAPACK Cholesky (MJX factors
the mass matrix, the Newton solver's Hessian and the implicit integrator's matrix with it) splits a
large batch over XLA's intra-op thread pool and blocks a pool thread until its chunks are done; when
two such calls run at once on a 2-thread pool (2 cores), both threads wait for chunks that no thread
is left to run, and the process sits at 0 % CPU forever. Batches of 128 never split here.
`scripts/mjx_cpu_hang_repro.py` reproduces it; docs/benchmarks.md has the measurements.
"""

from __future__ import annotations

import time
from functools import partial

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec
from mujoco import mjx

CPU_CHUNK_ENVS = 128


def enable_x64() -> None:
    """Run JAX in float64 (must happen before the first array is made)."""
    jax.config.update("jax_enable_x64", True)


class MjxBackend:
    """N MJX simulations. Arrays are JAX arrays, fresh after every step/reset (not live views)."""

    name = "mjx"
    live_views = False

    def __init__(self, model: mujoco.MjModel, num_envs: int, num_devices: int = 1) -> None:
        self.model = model
        self.num_envs = num_envs
        self.mx = mjx.put_model(model)
        devices = jax.devices()[: num_devices or len(jax.devices())]
        if num_envs % len(devices):
            raise ValueError(f"num_envs={num_envs} does not split evenly over {len(devices)} devices")
        self.devices = devices
        # One mesh axis over the env batch: each device steps num_envs / n_devices envs.
        mesh = Mesh(np.array(devices), ("envs",))
        self.sharding = NamedSharding(mesh, PartitionSpec("envs"))
        if len(devices) > 1:  # every device needs the (shared) model next to its envs
            self.mx = jax.device_put(self.mx, NamedSharding(mesh, PartitionSpec()))
        self._template = mjx.make_data(self.mx)
        batched = jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (num_envs, *x.shape)), self._template)
        self.data = self._shard(batched)
        self._ctrl = self.data.ctrl
        self._expanded: dict[str, np.ndarray] = {}
        self._compiled: dict[tuple, object] = {}
        self.compile_time_s = 0.0
        on_cpu = devices[0].platform == "cpu" and len(devices) == 1  # sharded batches stay whole
        self.num_chunks = num_chunks(num_envs, CPU_CHUNK_ENVS) if on_cpu else 1

    # ----- arrays the env reads -----
    @property
    def qpos(self) -> jax.Array:
        return self.data.qpos

    @property
    def qvel(self) -> jax.Array:
        return self.data.qvel

    @property
    def actuator_force(self) -> jax.Array:
        return self.data.actuator_force

    @property
    def sensordata(self) -> jax.Array:
        return self.data.sensordata

    # ----- commands -----
    def set_ctrl(self, ctrl: np.ndarray) -> None:
        self._ctrl = self._shard(jnp.asarray(ctrl, dtype=self.data.ctrl.dtype))

    def step(self, nstep: int) -> None:
        args = (self.mx, self._per_env_fields(), self.data, self._ctrl)
        key = ("step", nstep, tuple(sorted(self._expanded)))
        if key not in self._compiled:
            fn = jax.jit(env_chunks(partial(_substeps, nstep=nstep), self.num_chunks))
            self._compiled[key] = self._compile(fn, *args)
        self.data = self._compiled[key](*args)

    def reset(self, ids: np.ndarray, keyframe: int = -1) -> None:
        if keyframe >= 0:
            qpos = np.broadcast_to(self.model.key_qpos[keyframe], (len(ids), self.model.nq))
        else:
            qpos = np.broadcast_to(self.model.qpos0, (len(ids), self.model.nq))
        self.reset_to(ids, qpos, np.zeros((len(ids), self.model.nv)))

    def reset_to(self, ids: np.ndarray, qpos: np.ndarray, qvel: np.ndarray) -> None:
        """Fresh data (warm start, activations, time zeroed) with the given qpos/qvel for `ids`,
        forwarded so their derived quantities (sensors) describe the new state."""
        mask = np.zeros(self.num_envs, dtype=bool)
        mask[ids] = True
        full_qpos = np.asarray(self.data.qpos).copy()
        full_qvel = np.asarray(self.data.qvel).copy()
        full_qpos[ids], full_qvel[ids] = qpos, qvel
        key = ("reset", tuple(sorted(self._expanded)))
        args = (self.mx, self._per_env_fields(), self.data, self._shard(jnp.asarray(mask)))
        args = (*args, self._shard(jnp.asarray(full_qpos)), self._shard(jnp.asarray(full_qvel)))
        if key not in self._compiled:
            fn = jax.jit(env_chunks(partial(_reset_rows, self._template), self.num_chunks))
            self._compiled[key] = self._compile(fn, *args)
        self.data = self._compiled[key](*args)
        self._ctrl = self.data.ctrl

    def set_qvel(self, ids: np.ndarray, qvel: np.ndarray) -> None:
        """Overwrite the velocities of envs `ids` (e.g. a push), keeping the rest of their state."""
        full = np.asarray(self.data.qvel).copy()
        full[ids] = qvel
        self.data = self.data.replace(qvel=self._shard(jnp.asarray(full, dtype=self.data.qvel.dtype)))

    def unstable(self) -> np.ndarray:
        """MJX raises no warnings; the env's finiteness check catches exploded envs."""
        return np.zeros(self.num_envs, dtype=bool)

    def expand(self, field: str) -> np.ndarray:
        """Per-env values of an mjx.Model field, as a numpy array applied from the next step on."""
        if field not in self._expanded:
            value = np.asarray(getattr(self.mx, field))
            self._expanded[field] = np.broadcast_to(value, (self.num_envs, *value.shape)).copy()
        return self._expanded[field]

    def recompute_constants(self) -> None:
        """Nothing to do: MJX reads the expanded fields themselves (it keeps no gated constants)."""

    # ----- internals -----
    def _shard(self, x: jax.Array) -> jax.Array:
        return jax.device_put(x, self.sharding) if len(self.devices) > 1 else x

    def _per_env_fields(self) -> dict[str, jax.Array]:
        """The expanded model fields, (num_envs, ...) each: they replace the shared model's per env."""
        return {f: self._shard(jnp.asarray(v)) for f, v in self._expanded.items()}

    def _compile(self, fn, *args):
        start = time.perf_counter()
        compiled = fn.lower(*args).compile()
        self.compile_time_s += time.perf_counter() - start
        return compiled


def num_chunks(num_envs: int, max_chunk: int) -> int:
    """The fewest equal chunks of at most max_chunk envs (an env count with no such split ends up
    in chunks of one: correct, only slower)."""
    chunks = -(-num_envs // max_chunk)
    while num_envs % chunks:
        chunks += 1
    return chunks


def env_chunks(fn, chunks: int):
    """vmap of fn(model, *per_env) over the env axis of per_env, run as `chunks` sequential vmaps.

    lax.map's own batch_size cannot be used: it reshapes with -1, which fails on mjx.Data's
    zero-size fields."""
    batched = jax.vmap(fn, in_axes=(None, 0))
    if chunks == 1:
        return lambda m, *per_env: batched(m, per_env)

    def split(x: jax.Array) -> jax.Array:
        return x.reshape((chunks, x.shape[0] // chunks, *x.shape[1:]))

    def merge(x: jax.Array) -> jax.Array:
        return x.reshape((x.shape[0] * x.shape[1], *x.shape[2:]))

    def run(m, *per_env):
        out = jax.lax.map(partial(batched, m), jax.tree_util.tree_map(split, per_env))
        return jax.tree_util.tree_map(merge, out)

    return run


def _substeps(m: mjx.Model, per_env: tuple, nstep: int) -> mjx.Data:
    fields, d, ctrl = per_env
    m = m.replace(**fields)
    d = d.replace(ctrl=ctrl)
    d, _ = jax.lax.scan(lambda d, _: (mjx.step(m, d), None), d, None, length=nstep)
    return d


def _reset_rows(template: mjx.Data, m: mjx.Model, per_env: tuple) -> mjx.Data:
    fields, d, mask, qpos, qvel = per_env
    m = m.replace(**fields)
    fresh = mjx.forward(m, template.replace(qpos=qpos, qvel=qvel))
    return jax.tree_util.tree_map(lambda new, old: jnp.where(mask, new, old), fresh, d)
