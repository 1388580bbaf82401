"""Random keys by folding indices into the seed: the one helper every study can draw its keys from.

`fold_keys(seed, a, b, ...)` is `fold_in(... fold_in(fold_in(key(seed), a), b) ..., ·)`, batched
over the index arrays (scalars broadcast). Which indices a study folds in (its key rule: the
setting, the material, the trial) is the study's to say; this helper only does the folding, the
same way for all of them.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np


@functools.lru_cache(maxsize=None)
def _chain(arity: int):
    f = jax.random.fold_in

    def one(key, *ids):
        for i in ids:
            key = f(key, i)
        return key

    return jax.jit(jax.vmap(one, in_axes=(None,) + (0,) * arity))


def fold_keys(seed: int, *ids) -> jax.Array:
    """(B,) keys fold_in(…fold_in(key(seed), ids[0])…, ids[-1]), element by element.

    Args:
      seed: the base seed.
      ids: index arrays (B,) or scalars, folded in this order (uint32).

    Returns:
      (B,) typed JAX keys (B = 1 when every index is a scalar).
    """
    arrs = np.broadcast_arrays(*(np.atleast_1d(np.asarray(i)) for i in ids))
    return _chain(len(arrs))(jax.random.key(seed), *(jnp.asarray(a, jnp.uint32) for a in arrs))
