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
    visited voxels keep their own Ω and U.

    `x.knearest` (K, V) lists every voxel's nearest visited voxels in that order (−1 where fewer
    are visited); the kernel keeps it touch by touch, so the reading costs O(V) per touch."""
    total = jnp.zeros(x.omega.shape, jnp.float32)
    count = jnp.zeros(x.omega.shape, jnp.float32)
    for r in range(3):
        nb = x.knearest[r]
        found = nb >= 0
        total = total + jnp.where(found, x.omega[jnp.maximum(nb, 0)], 0.0)
        count = count + found
    return jnp.where(x.visited, x.omega, total / jnp.maximum(count, 1.0)), x.U
