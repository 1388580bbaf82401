"""A reading of your own, for `--reading examples/my_reading.py:knn3` (or `hapjax.simulate(...,
reading="examples/my_reading.py:knn3")`, or `reading:` in a YAML study).

A reading takes (inputs, params) — `hapjax.model.readings.ReadingInputs` of one trial and the
traced `ExploreParams` — and returns (omega, U) or (omega, U, S), each of shape (V,) over the
grid's voxels in C order. It must be a pure JAX function: hapjax jits it and vmaps it over trials.
"""

import jax.numpy as jnp


def knn3(x, params):
    """Ω of an unvisited voxel is the mean Ω of its 3 nearest visited voxels (the earliest visited
    first on ties; all of them while fewer than 3 are visited); U = 1 for unvisited voxels;
    visited voxels keep their own Ω and U."""
    H = x.path.shape[0]
    rank = jnp.arange(H)                                            # place on the path = visit order
    pc = x.coords[jnp.maximum(x.path, 0)]                           # (H, 3)
    d2 = jnp.sum((x.coords[:, None, :] - pc[None, :, :]) ** 2, axis=-1)   # (V, H), exact integers
    big = jnp.iinfo(jnp.int32).max
    # a unique key per (voxel, visited voxel): by distance, then by visit order
    key = jnp.where((rank < x.n_visited)[None, :], d2 * H + rank[None, :], big)
    total = jnp.zeros(key.shape[0], jnp.float32)
    count = jnp.zeros(key.shape[0], jnp.float32)
    for _ in range(3):                                              # the three smallest keys
        m = jnp.min(key, axis=1)
        found = m < big                                             # fewer than 3 visited: fewer
        total = total + jnp.where(found, x.omega[jnp.maximum(x.path[m % H], 0)], 0.0)
        count = count + found
        key = jnp.where(key == m[:, None], big, key)
    return jnp.where(x.visited, x.omega, total / jnp.maximum(count, 1.0)), x.U
