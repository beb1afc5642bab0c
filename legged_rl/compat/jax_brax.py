"""Give brax 0.14.2 the `jax.device_put_replicated` that jax 0.10 removed.

brax's PPO/SAC/APG trainers still call it to copy the training state onto every local device
before their `pmap`. The replacement keeps its contract: each leaf gains a leading axis of length
len(devices), one slice per device.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np


def device_put_replicated(tree, devices):
    devices = list(devices)
    mesh = jax.sharding.Mesh(np.array(devices), ("devices",))
    sharding = jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec("devices"))

    def replicate(leaf):
        stacked = jnp.broadcast_to(jnp.asarray(leaf), (len(devices),) + jnp.shape(leaf))
        return jax.device_put(stacked, sharding)

    return jax.tree_util.tree_map(replicate, tree)


def install() -> None:
    """Idempotent; leaves a jax that still has the function alone."""
    try:
        jax.device_put_replicated  # noqa: B018 - probing for the attribute is the point
    except AttributeError:
        jax.device_put_replicated = device_put_replicated
