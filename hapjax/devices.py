"""The local devices as a one-axis batch mesh (`jax.sharding`), shared by `simulate` and the sweep.

A batch is sharded along its leading axis over `Mesh(devices, ('batch',))`; the fast kernel then
runs under `shard_map` (`explore.run_batch(mesh=...)`). Trial keys are folded per trial, so the
results do not depend on the device count.
"""

from __future__ import annotations

import numpy as np


def batch_mesh(n_devices: int | None = None):
    """A one-axis ('batch',) mesh over the first `n_devices` local devices (default: all)."""
    import jax
    from jax.sharding import Mesh

    devs = jax.local_devices()
    return Mesh(np.array(devs[:n_devices] if n_devices else devs), ("batch",))


def shard_batch(tree, mesh):
    """`tree`'s leaves, split along their leading axis over the mesh."""
    import jax
    from jax.sharding import NamedSharding, PartitionSpec as P

    return jax.device_put(tree, NamedSharding(mesh, P("batch")))


def replicate(tree, mesh):
    """`tree`'s leaves, a copy on every device of the mesh."""
    import jax
    from jax.sharding import NamedSharding, PartitionSpec as P

    return jax.device_put(tree, NamedSharding(mesh, P()))
