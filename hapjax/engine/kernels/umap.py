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
from hapjax.engine.kernels.levels import U_WINDOW, WindowLayout, interior, sq_dists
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


def touched_cells(lay: WindowLayout, near, params, nU, v, tv, pv, Ov, Uv, own, LUp):
    """Batch level, B trials after their touch at v (first visit tv, posterior pv (B, N), Ω and U
    Ov, Uv (B,), from `window.update`; ownership keys own (B, X, Y·Z); near () from
    `near_touch`): each touched voxel's cell written in padded log P(U|O) (B, ·).

    A touch changes no voxel at d² ≥ u_far from it: such a voxel of the new cell held its former
    owner's value at ∞ (that owner lies no nearer), which is the new owner's (`Cell.u_far`). So
    when every trial's u_far is within the window of half-width U_WINDOW, and none is at its
    first touch (which rewrites the initial map everywhere), only that window around v is
    rewritten (`window_cells`); else the whole grid is (`grid_cells`)."""
    return jax.lax.cond(near, partial(window_cells, lay), partial(grid_cells, lay),
                        params, nU, v, tv, pv, Ov, Uv, own, LUp, lay.u_cell.u_far(params))


def near_touch(lay: WindowLayout, params, j):
    """() whether a touch of the batch changes the maps only within U_WINDOW of the touched voxel:
    every trial's u_far (params batched (B,)) is at most (U_WINDOW + 1)² and none is at its
    first touch (j (B,))."""
    return jnp.all(lay.u_cell.u_far(params) <= (U_WINDOW + 1) ** 2) & jnp.all(j > 0)


def window_of(lay: WindowLayout, xyz):
    """One trial: the start (3,) of the window of half-width U_WINDOW around voxel xyz, clipped
    into the grid, its shape, and its voxels' squared distances to xyz (shape, int32)."""
    shape = lay.shape
    W = tuple(min(2 * U_WINDOW + 1, q) for q in shape)
    start = jnp.clip(xyz - U_WINDOW, 0, jnp.asarray(shape, jnp.int32) - jnp.asarray(W, jnp.int32))
    ax = [(start[i] + jnp.arange(W[i], dtype=jnp.int32) - xyz[i]) ** 2 for i in range(3)]
    return start, W, ax[0][:, None, None] + ax[1][None, :, None] + ax[2][None, None, :]


def _rows(lay: WindowLayout, params, nU, pv, Ov, Uv, R: int, ready):
    """(B, R + 1) log P(U|O) of each touched cell at the grid's R smallest squared distances and
    at ∞, in buffers of their own: a gather fused into the row's producer re-evaluated the
    entropy at every voxel, as scalar code."""
    d2_row = jnp.asarray(np.append(lay.d2_vals[:R], np.inf), jnp.float32)
    return _materialize(jax.vmap(partial(touched_lu, lay, d2=d2_row))(params, nU, pv, Ov, Uv), ready)


def window_cells(lay: WindowLayout, params, nU, v, tv, pv, Ov, Uv, own, LUp, uf):
    """`touched_cells` where every trial's u_far (uf (B,)) lies within the window of half-width
    U_WINDOW: the window around v (clipped into the grid) rewritten from a row of the d² below
    (U_WINDOW + 1)² and ∞."""
    shape, H = lay.shape, lay.horizon
    top = (U_WINDOW + 1) ** 2 - 1
    R = int(np.searchsorted(lay.d2_vals, top, side="right"))          # the d² ≤ top on the grid
    rows = _rows(lay, params, nU, pv, Ov, Uv, R, v[0] >= 0)
    # integer d² -> row entry; entry R (∞) past top
    at_d2 = jnp.asarray(np.append(np.minimum(lay.at_np[:top + 1], R), R), jnp.int32)

    def one(LUp, own, v, tv, row, uf):
        start, W, d2 = window_of(lay, unflatten(v, shape))
        mine = jax.lax.dynamic_slice(own.reshape(shape), start, W) == d2 * H + tv
        far = d2.astype(jnp.float32) >= uf
        vals = row[at_d2[jnp.where(far, top + 1, jnp.minimum(d2, top + 1))]]
        at = start + jnp.asarray(lay.pw, jnp.int32)
        old = jax.lax.dynamic_slice(LUp.reshape(lay.Psh), at, W)
        return jax.lax.dynamic_update_slice(LUp.reshape(lay.Psh), jnp.where(mine, vals, old), at).reshape(-1)

    return jax.vmap(one)(LUp, own, v, tv, rows, uf)


def grid_cells(lay: WindowLayout, params, nU, v, tv, pv, Ov, Uv, own, LUp, uf):
    """`touched_cells` over the whole grid: each touched voxel's cell written from its row and its
    value at ∞, or voxel by voxel where the cell reaches squared distances between the row's last
    and u_far. The row holds the grid's `u_row` smallest squared distances where every trial's
    u_far lies within them, else its `u_row_wide` smallest (at σ = 4.8 under `decay-omega`, its
    Table II fit, the voxel-by-voxel path took 80 % of the touch)."""
    if lay.u_row_wide == lay.u_row:
        return _grid_cells(lay, lay.u_row, params, nU, v, tv, pv, Ov, Uv, own, LUp, uf)
    short = jnp.all(uf <= float(lay.d2_vals[lay.u_row - 1]))
    return jax.lax.cond(short, partial(_grid_cells, lay, lay.u_row), partial(_grid_cells, lay, lay.u_row_wide),
                        params, nU, v, tv, pv, Ov, Uv, own, LUp, uf)


def _grid_cells(lay: WindowLayout, R: int, params, nU, v, tv, pv, Ov, Uv, own, LUp, uf):
    """`grid_cells` from a row of the grid's R smallest squared distances."""
    H = lay.horizon
    rows = _rows(lay, params, nU, pv, Ov, Uv, R, v[0] >= 0)
    d2 = jax.vmap(lambda v: sq_dists(lay, unflatten(v, lay.shape)))(v)          # (B, X, Y·Z)
    mine = own == d2 * H + tv[:, None, None]
    far = d2.astype(jnp.float32) >= uf[:, None, None]                       # U is its value at ∞
    # the rows by integer d² up to the row's last, and at ∞ after it: one gather over the grid
    top = int(lay.d2_vals[R - 1])
    by_d2 = jnp.take(rows, jnp.asarray(np.append(lay.at_np[:top + 1], R), jnp.int32), axis=1)
    at_row = jnp.where(far, top + 1, jnp.minimum(d2, top)).reshape(d2.shape[0], -1)
    # gathered apart from the write: fused into it the gather ran over the padded map, as scalar code
    vals = _materialize(jnp.take_along_axis(by_d2, at_row, axis=1), v[0] >= 0)
    LUp = jax.vmap(partial(write_cell, lay))(LUp, mine, vals)
    if R == len(lay.d2_vals):       # the row holds every squared distance on the grid
        return LUp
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
