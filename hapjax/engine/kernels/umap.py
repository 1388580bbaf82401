"""log P(U|O) as a map under a cell-wise reading with `Cell.u_far` (`nearest-decay`,
`decay-omega`): the window kernel keeps it as it does for `nearest`.

Under a cell-wise reading (`readings.Cell`) a voxel's U depends only on its owner and its squared
distance d² to it, so a touch changes U only over the touched voxel's own cell, where the touched
voxel is the owner. `touched_cells` writes that cell from one row of the cell's log P(U|O): at
the grid's `u_row` smallest squared distances and at ∞, which holds at every d² ≥ u_far (the
cell's promise), gathered by each voxel's d². A trial whose u_far lies beyond the row (σ > 2.48
on the paper's grid) has its cell evaluated voxel by voxel at batch level, a few trials at a time
(`far_update`). Each value is the cell's U at that voxel's owner and d², as the generic kernel's
reading computes it over the grid; the kernels-agree tests hold the trials to it.
"""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from hapjax.engine.kernels.bounds import tiles_of
from hapjax.engine.kernels.cells import at_v
from hapjax.engine.kernels.common import _materialize, unflatten
from hapjax.engine.kernels.levels import WindowLayout, interior, sq_dists
from hapjax.engine.kernels.pool import k_at_a_time
from hapjax.model import target as tar


def touched_lu(lay: WindowLayout, p, nU, pv, Ov, Uv, d2):
    """log P(U|O) of the touched voxel's cell (posterior pv, Ω Ov, U Uv) at squared distances d2
    (n,) float32, one trial."""
    U = lay.u_cell.U(at_v(pv, Ov, Uv, d2), p)
    return tar.log_beta(U, p.beta_U_a, p.beta_U_b, nU)


def write_cell(lay: WindowLayout, LUp, mine, vals):
    """Padded log P(U|O) (flat) with the voxels `mine` (X, Y·Z) set to `vals` (X, Y·Z)."""
    new = jnp.where(mine.reshape(lay.shape), vals.reshape(lay.shape), interior(lay, LUp))
    return jax.lax.dynamic_update_slice(LUp.reshape(lay.Psh), new, lay.pw).reshape(-1)


def touched_cells(lay: WindowLayout, params, nU, v, tv, pv, Ov, Uv, own, LUp):
    """Batch level, B trials after their touch at v (first visit tv, posterior pv (B, N), Ω and U
    Ov, Uv (B,), from `window.update`; ownership keys own (B, X, Y·Z)): each touched voxel's cell
    written in padded log P(U|O) (B, ·) from its row and its value at ∞, or voxel by voxel where
    the cell reaches squared distances between the row's last and u_far."""
    R, H = lay.u_row, lay.horizon
    d2_row = jnp.asarray(np.append(lay.d2_vals[:R], np.inf), jnp.float32)
    # the rows in buffers of their own: a gather fused into the row's producer re-evaluated the
    # entropy at every voxel, as scalar code
    rows = _materialize(jax.vmap(partial(touched_lu, lay, d2=d2_row))(params, nU, pv, Ov, Uv), v[0] >= 0)
    d2 = jax.vmap(lambda v: sq_dists(lay, unflatten(v, lay.shape)))(v)          # (B, X, Y·Z)
    mine = own == d2 * H + tv[:, None, None]
    far = (d2.astype(jnp.float32) >= lay.u_cell.u_far(params)[:, None, None])  # U is its value at ∞
    # the rows by integer d² up to the row's last, and at ∞ after it: one gather over the grid
    top = int(lay.d2_vals[R - 1])
    by_d2 = jnp.take(rows, jnp.asarray(np.append(lay.at_np[:top + 1], R), jnp.int32), axis=1)
    at_row = jnp.where(far, top + 1, jnp.minimum(d2, top)).reshape(d2.shape[0], -1)
    # gathered apart from the write: fused into it the gather ran over the padded map, as scalar code
    vals = _materialize(jnp.take_along_axis(by_d2, at_row, axis=1), v[0] >= 0)
    LUp = jax.vmap(partial(write_cell, lay))(LUp, mine, vals)
    beyond = jnp.any(mine & ~far & (d2 > top), axis=(1, 2))
    return far_update(lay, params, nU, pv, Ov, Uv, d2, mine, LUp, beyond, max(1, lay.B // 8))


def far_update(lay: WindowLayout, params, nU, pv, Ov, Uv, d2, mine, LUp, far, K: int):
    """Batch level: the trials `far` (B,) whose cell (`mine`, at squared distances `d2`, each
    (B, X, Y·Z)) reaches beyond the row, their cells written voxel by voxel, K trials at a time
    (none when no trial is far)."""
    def some(LUp, ids):
        p, nU_, pv_, Ov_, Uv_, d2_, mine_, LU = jax.tree_util.tree_map(
            lambda x: jnp.take(x, ids, axis=0, mode="clip"), (params, nU, pv, Ov, Uv, d2, mine, LUp))
        # evaluated apart from the write (fused, the entropy ran over the padded map as scalar code)
        vals = _materialize(jax.vmap(lambda p, n, pv, O, U, d: touched_lu(
            lay, p, n, pv, O, U, d.reshape(-1).astype(jnp.float32)))(p, nU_, pv_, Ov_, Uv_, d2_), ids[0] >= 0)
        got = jax.vmap(partial(write_cell, lay))(LU, mine_, vals)
        return LUp.at[ids].set(got, mode="drop")

    return k_at_a_time(far, K, some, LUp)


def tile_max(lay: WindowLayout, LUp):
    """Per trial (batched): each tile's max of log P(U|O), exact."""
    return jax.vmap(lambda m: tiles_of(interior(lay, m), jnp.max, lay.shape))(LUp)
