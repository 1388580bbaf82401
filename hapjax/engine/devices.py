"""The local devices as a one-axis batch mesh (`jax.sharding`), shared by `simulate` and the sweep.

A batch is sharded along its leading axis over `Mesh(devices, ('batch',))`; the fast kernel then
runs under `shard_map` (`explore.run_batch(mesh=...)`). Trial keys are folded per trial, so the
results do not depend on the device count.
"""

from __future__ import annotations

import numpy as np


def device_count(n_devices: int | None = None) -> int:
    """How many local devices to shard over: `n_devices`, checked against the local count, or
    all of them (None)."""
    import jax

    from hapjax.errors import HapjaxError

    n_local = jax.local_device_count()
    n = n_local if n_devices is None else int(n_devices)
    if not 1 <= n <= n_local:
        raise HapjaxError(f"n_devices={n_devices!r} must be in 1..{n_local} (the local devices)")
    return n


def padded(n: int, n_devices: int) -> int:
    """n rounded up to a multiple of n_devices: the batch shape that shards evenly."""
    return -(-n // n_devices) * n_devices


def batch_mesh(n_devices: int | None = None):
    """A one-axis ('batch',) mesh over the first `n_devices` local devices (default: all); None
    for one device, where a run takes no mesh (`simulate` and a sweep then run the same program:
    a one-device mesh would be another)."""
    import jax
    from jax.sharding import Mesh

    devs = jax.local_devices()
    devs = devs[:n_devices] if n_devices else devs
    return Mesh(np.array(devs), ("batch",)) if len(devs) > 1 else None


def shard_batch(tree, mesh):
    """`tree`'s leaves, split along their leading axis over the mesh (None: `tree` as it is)."""
    if mesh is None:
        return tree
    import jax
    from jax.sharding import NamedSharding
    from jax.sharding import PartitionSpec as P

    return jax.device_put(tree, NamedSharding(mesh, P("batch")))


def replicate(tree, mesh):
    """`tree`'s leaves, a copy on every device of the mesh (None: `tree` as it is)."""
    if mesh is None:
        return tree
    import jax
    from jax.sharding import NamedSharding
    from jax.sharding import PartitionSpec as P

    return jax.device_put(tree, NamedSharding(mesh, P()))
