"""The MJX backend: the same batched-simulation interface over `mujoco.mjx` under jit(vmap(...)).

All substeps of a control step run in one `jax.lax.scan`; one compile per run (timed, reported as
`compile_time_s`). Envs can be sharded over several JAX devices along the batch axis. On a CPU
this is the slow path (see docs/benchmarks.md); it is what carries a task to accelerators.

Known problem (jaxlib 0.10.2 on this 2-core CPU): from about 256 envs on, executing these programs
can deadlock inside XLA's CPU runtime (every thread parked in a futex, no CPU use). 128 envs and
fewer ran reliably here; turning off async dispatch or Eigen threading did not cure it.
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
        model = self._batched_model()
        key = ("step", nstep, tuple(sorted(self._expanded)))
        if key not in self._compiled:
            fn = jax.jit(jax.vmap(partial(_substeps, nstep=nstep), in_axes=(self._model_axes(), 0, 0)))
            self._compiled[key] = self._compile(fn, model, self.data, self._ctrl)
        self.data = self._compiled[key](model, self.data, self._ctrl)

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
        model = self._batched_model()
        args = (model, self.data, self._shard(jnp.asarray(mask)), self._shard(jnp.asarray(full_qpos)))
        args = (*args, self._shard(jnp.asarray(full_qvel)))
        if key not in self._compiled:
            in_axes = (self._model_axes(), 0, 0, 0, 0)
            fn = jax.jit(jax.vmap(partial(_reset_rows, self._template), in_axes=in_axes))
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

    def _batched_model(self) -> mjx.Model:
        if not self._expanded:
            return self.mx
        return self.mx.replace(**{f: self._shard(jnp.asarray(v)) for f, v in self._expanded.items()})

    def _model_axes(self):
        axes = jax.tree_util.tree_map(lambda _: None, self.mx)
        return axes.replace(**{f: 0 for f in self._expanded}) if self._expanded else None

    def _compile(self, fn, *args):
        start = time.perf_counter()
        compiled = fn.lower(*args).compile()
        self.compile_time_s += time.perf_counter() - start
        return compiled


def _substeps(m: mjx.Model, d: mjx.Data, ctrl: jax.Array, nstep: int) -> mjx.Data:
    d = d.replace(ctrl=ctrl)
    d, _ = jax.lax.scan(lambda d, _: (mjx.step(m, d), None), d, None, length=nstep)
    return d


def _reset_rows(
    template: mjx.Data, m: mjx.Model, d: mjx.Data, mask: jax.Array, qpos: jax.Array, qvel: jax.Array
) -> mjx.Data:
    fresh = mjx.forward(m, template.replace(qpos=qpos, qvel=qvel))
    return jax.tree_util.tree_map(lambda new, old: jnp.where(mask, new, old), fresh, d)
