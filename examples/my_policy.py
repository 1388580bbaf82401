"""A policy of your own, for `--policy examples/my_policy.py:salient_neighbour` (or
`hapjax.simulate(..., policy="examples/my_policy.py:salient_neighbour")`, `--set policy=...` in a
sweep, a `policy` design column, or `policy:` in a YAML study).

A policy takes one argument — `hapjax.model.policies.PolicyInputs` of one trial after a touch:
the maps Ω, U, S, I, their log densities LI, LU, LS, the visited and covered voxels, the
benchmark, coordinates, ô (`last`), this touch's key, the reading's inputs (`inputs`: the path,
posteriors, nearest visited voxels) and the traced parameters — and returns the flat index
(int32, C order over (x, y, z)) of the voxel to touch next. It must be a pure JAX function:
hapjax jits it and vmaps it over trials. What it does not read is not computed (the Sobel S only
for a policy that reads S or LS).
"""

import jax.numpy as jnp


def salient_neighbour(x):
    """Follow the edge greedily: touch the unvisited voxel next to ô (Chebyshev distance 1) with
    the highest saliency S, ties to the lowest index; when every neighbour is visited, π_tar's
    argmax of log P(I|O) + log P(U|O) + log P(S|O,T)."""
    near = jnp.max(jnp.abs(x.coords - x.coords[x.last]), axis=-1) == 1
    fresh = near & ~x.visited
    best = jnp.argmax(jnp.where(fresh, x.S, -jnp.inf))
    return jnp.where(jnp.any(fresh), best, jnp.argmax(x.LI + x.LU + x.LS)).astype(jnp.int32)


def most_salient(x):
    """The voxel of highest S anywhere (ties to the lowest index): a policy that reads S only."""
    return jnp.argmax(x.S).astype(jnp.int32)
