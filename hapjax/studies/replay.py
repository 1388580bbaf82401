"""A recorded trial replayed touch by touch with the dense reference: the maps the engine maximised.

Used by the ladder stage of `hapjax reproduce` (numbers) and by `hapjax.io.animate` (frames).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from hapjax.engine.kernels import dense_maps, flat_index
from hapjax.errors import HapjaxError
from hapjax.model import perception as per


def replay_maps(table, scenario, params, config, path_xyz, e, c, l):
    """Per touch j < l: (I, U, Ω_fill, S, score, perceived MAP material) after touch j, as (l, X, Y, Z).

    Perceived material is −1 where unvisited. π_tar under `nearest` or `prior` only (the
    readings `dense_maps` computes); another configuration is refused, not drawn as `prior`.
    """
    if not config.fast:
        raise HapjaxError(f"replay_maps draws pi_tar under nearest or prior, not reading {config.reading!r} "
                          f"with policy {config.policy!r}")
    shape = scenario.shape
    V = int(np.prod(shape))
    flat = np.asarray(flat_index(jnp.asarray(path_xyz[:l]), shape))

    def step(carry, inp):
        loglik, vt = carry
        v, ee, cc, j = inp
        loglik = loglik.at[v].add(per.log_likelihood(table, ee, cc))
        vt = vt.at[v].min(j)
        I, U, Om, S, score = dense_maps(table, scenario, params, loglik, vt, v, config)
        mat = jnp.where(vt < jnp.iinfo(jnp.int32).max, jnp.argmax(loglik, axis=1), -1)
        return (loglik, vt), (I, U, Om, S, score, mat)

    init = (jnp.zeros((V, table.n), jnp.float32), jnp.full((V,), jnp.iinfo(jnp.int32).max, jnp.int32))
    xs = (jnp.asarray(flat), jnp.asarray(e[:l]), jnp.asarray(c[:l]), jnp.arange(l, dtype=jnp.int32))
    _, outs = jax.jit(lambda i, x: jax.lax.scan(step, i, x))(init, xs)
    return [np.asarray(o).reshape((l,) + shape) for o in outs]
