"""The window kernel ("fast", the engine): a batch of trials whose argmax is searched in windows
around ô and proved to be the global one.

The same trials as `incremental.trial` and `dense.trial_dense`, touch for touch (tested). A
touch, per trial, runs these stages in order (`step`):

1. `sense` — sample E, C at the target (a scan block's normal draws are made at once), coverage
   and the stop rule (`common._touch_common`);
2. `update` — the touched voxel's posterior, U, Ω and log P(U|O) (log-likelihoods stored by
   first-visit touch, not by voxel); the `nearest` fill in one pass over the grid with the key
   d²·H + first-visit touch (the smallest key owns a voxel); the tile bounds widened or raised
   (`bounds`), giving Ŝ, a bound on S per tile;
3. `tile_bound` — R̂ per tile, an upper bound on log P(U|O) + log P(S|O,T) there;
4. `select` — the score (eq:equationMain) in the (2r+1)² window around ô (`search_window`);
   the window's best is the global argmax when it beats every tile's bound
   sup{log P(I|O) beyond the tile's distance and the window} + R̂ by PROOF_MARGIN. Trials not
   proved go to the next, wider window in a few slots (`refine`), and finally to the full grid
   (`search_full`).

`block_start` makes the tile bounds exact before each scan block. Under a reading whose cell has
no proof (`readings.Cell.proof` False: `nearest-all`, `decay-omega`) there are no windows and no
bounds: log P(S|O,T) is kept as a map too and stage 4 is the argmax over the whole grid
(`smap`). How and why, with the profile and the design decisions measured: docs/performance.md.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
from jax.scipy.special import betaln

from hapjax.engine.kernels.bounds import (
    S_BINS,
    box_sq_distance,
    log_beta_sup,
    raise_tile_max_saliency,
    sup_bin,
    tiles_of,
    widen_tile_bounds,
    with_neighbours,
)
from hapjax.engine.kernels.cells import at_v, hull, log_beta_sup_on, owned
from hapjax.engine.kernels.common import (
    BLOCK,
    TrialResult,
    _finish,
    _materialize,
    _select,
    _touch_common,
    flat_index,
    log_inhibition,
    max_sq_distance,
    touch_normals,
    unflatten,
)
from hapjax.engine.kernels.levels import (  # noqa: F401
    WINDOW_RADII,
    WindowLayout,
    WindowLevel,
    interior,
    reach_offsets,
    sq_dists,
    window_layout,
)
from hapjax.engine.kernels.pool import k_at_a_time, k_or_all, param_table, put, run_pool
from hapjax.engine.kernels.smap import initial_ls, log_S, refresh, search_all
from hapjax.engine.kernels.umap import near_touch, tile_max, touched_cells, window_of, write_cell
from hapjax.model import perception as per
from hapjax.model import target as tar
from hapjax.model.config import ExploreConfig
from hapjax.model.materials import MaterialTable
from hapjax.model.params import ExploreParams
from hapjax.model.scenarios import Scenario

#: Safety margin of a window's proof (log units); float rounding of the bound's terms is < 1e-5.
PROOF_MARGIN = 1e-3


def window_fits(shape, horizon) -> bool:
    """The window kernel's ownership key d²·H + t fits in int32 for this grid and horizon."""
    return (max_sq_distance(shape) + 1) * (horizon + 1) < 2**31


# ============================================================================ per-trial tables

@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class WindowTables:
    """What a trial computes once from its parameters (leading axis B)."""

    LI_d2: jax.Array      # log P(I|O) at the grid's squared distances (B, n_d2)
    LI_all: jax.Array     # log P(I|O) at every integer d² up to the grid's largest (B, max d² + 1)
    LI_sup: jax.Array     # its suffix max: the sup at distances ≥ each (B, n_d2)
    LI_wins: tuple        # log P(I|O) of each window level's outputs, −∞ on junk (B, n_out)
    qS: tuple             # P(S|O,T)'s a, b and betaln(a, b), each (B,)
    nU: jax.Array         # betaln of P(U|O)'s parameters (B,)
    LU_one: jax.Array     # log P(U|O) at U = 1, an unvisited voxel's (B,)
    S_sup: jax.Array      # sup log P(S|O,T) on [0, k/S_BINS] (B, S_BINS + 1)
    LI_tab: jax.Array     # without windows: log P(I|O) at every offset (B, 2X − 1, 2Y − 1[, 2Z − 1]), z dropped on a one-voxel-thick grid; else empty


def window_tables(lay: WindowLayout, params: ExploreParams) -> WindowTables:
    """The per-trial tables. The three Beta normalisers come from one betaln call (each call site
    compiles to some twenty XLA kernels)."""
    nI, nU, nS = betaln(jnp.stack([params.beta_I_a, params.beta_U_a, params.beta_S_a]),
                        jnp.stack([params.beta_I_b, params.beta_U_b, params.beta_S_b]))

    def setup(p, nI):
        LI_d2 = log_inhibition(p, lay.shape, jnp.asarray(lay.d2_vals), nI)
        LI_sup = jax.lax.cummax(LI_d2, reverse=True)
        wins = tuple(jnp.where(L.junk, -jnp.inf, LI_d2[lay.at_np[L.od2]]) for L in lay.levels)
        return LI_d2, LI_sup, wins

    LI_d2, LI_sup, LI_wins = jax.vmap(setup)(params, nI)
    qS = (params.beta_S_a, params.beta_S_b, nS)
    LU_one = tar.log_beta(jnp.float32(1.0), params.beta_U_a, params.beta_U_b, nU)
    # the bound R̂ reads sup log P(S|O,T) on [0, Ŝ] from this table (`sup_bin`)
    S_sup = log_beta_sup(jnp.arange(S_BINS + 1, dtype=jnp.float32)[None, :] / S_BINS,
                         qS[0][:, None], qS[1][:, None], log_norm=qS[2][:, None])
    # the full-grid search reads LI_all by d²: through the constant `at` table inside its loop
    # XLA:CPU gathered by a chain of selects (747 µs a trial-touch on the paper's grid)
    LI_all = LI_d2[:, lay.at_np]
    # the whole-grid search slices it around ô (`smap.search_all`): a gather by d² ran as scalar code
    g = np.meshgrid(*(np.arange(-(q - 1), q) ** 2 for q in (lay.shape[:2] if lay.two_d else lay.shape)), indexing="ij")
    offsets = sum(g) if lay.full else np.zeros((0,) * len(g), np.int64)     # each offset's d² (`offsets_sq`)
    return WindowTables(LI_d2=LI_d2, LI_all=LI_all, LI_sup=LI_sup, LI_wins=LI_wins, qS=qS, nU=nU, LU_one=LU_one,
                        S_sup=S_sup, LI_tab=LI_all[:, offsets])


# ============================================================================ state

@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class WindowState:
    """The carry of the scan over touches; every leaf has the leading batch axis B."""

    loglik: jax.Array     # log-likelihoods by first-visit touch (B, H', N)
    LU: jax.Array         # log P(U|O), padded with −∞ by the widest window's halo (B, prod(Psh))
    LU_t: jax.Array       # per tile: max log P(U|O) (B, *Tq)
    nmax: jax.Array       # nearest: bound on max Ω over tile + neighbours; prior: on max S (B, *Tq)
    nmin: jax.Array       # nearest: bound on min Ω over tile + neighbours (B, *Tq)
    nkey: jax.Array       # nearest: max ownership key over tile + neighbours at the block start
    fill: jax.Array       # Ω as the saliency reads it (B, X, Y·Z), or (`fill_shape`) row-padded
    own: jax.Array        # ownership key d²·H + first-visit touch of each voxel (B, X, Y·Z)
    tfirst: jax.Array     # first-visit touch of each voxel (B, V)
    covered: jax.Array    # benchmark voxels covered, padded grid (B, X+2, Y+2, Z+2)
    n_cov: jax.Array      # (B,)
    l: jax.Array          # touches so far (B,)
    gamma: jax.Array      # Γ so far (B,)
    done: jax.Array       # stopped (B,)
    target: jax.Array     # the next touch (B,)
    n_full: jax.Array     # touches that went past each window level (B, levels)
    post_tv: jax.Array    # cell-wise readings: posterior by first-visit touch, material first (B, N, H'); else (B, N, 0)
    U_tv: jax.Array       # ... its U (B, H') or (B, 0)
    O_tv: jax.Array       # ... its Ω (B, H') or (B, 0)
    LS: jax.Array         # without windows (`WindowLayout.full`): log P(S|O,T) (B, V); else (B, 0)


def fill_shape(lay: WindowLayout) -> tuple:
    """One trial's fill: (X, Y·Z) rows, or under `lay.fill_rows` the flat rows of `target.pad_rows`
    (its edge rows replicated, a spare voxel at each end), which the fill's pass keeps so
    (`update`) and `smap.grid_ls` reads without a pad."""
    X, Y = lay.shape[:2]
    return ((X + 2) * Y + 2,) if lay.fill_rows else (X, lay.YZ)


def init_state(lay: WindowLayout, scenario: Scenario, tables: WindowTables, N: int) -> WindowState:
    X, Y, Z = lay.shape
    B, H, V, Tq = lay.B, lay.horizon, lay.V, lay.Tq
    big = jnp.iinfo(jnp.int32).max
    in_grid = jnp.pad(jnp.ones(lay.shape, bool), [(w, w) for w in lay.pw]).reshape(-1)
    Hp = -(-H // BLOCK) * BLOCK
    Hc = Hp if lay.cell is not None else 0
    return WindowState(
        loglik=jnp.zeros((B, Hp, N), jnp.float32),
        LU=jnp.where(in_grid[None, :], tables.LU_one[:, None], -jnp.inf).astype(jnp.float32),
        LU_t=jnp.broadcast_to(tables.LU_one.reshape((B,) + (1,) * len(Tq)), (B,) + Tq).astype(jnp.float32),
        nmax=jnp.full((B,) + Tq, 0.5, jnp.float32), nmin=jnp.full((B,) + Tq, 0.5, jnp.float32),
        nkey=jnp.full((B,) + Tq, big, jnp.int32),
        fill=jnp.full((B,) + fill_shape(lay), 0.5, jnp.float32),
        own=jnp.full((B, X, lay.YZ), big, jnp.int32),
        tfirst=jnp.full((B, V), big, jnp.int32),
        covered=jnp.zeros((B,) + tuple(s + 2 for s in lay.shape), bool),
        n_cov=jnp.zeros((B,), jnp.int32), l=jnp.zeros((B,), jnp.int32),
        gamma=jnp.zeros((B,), jnp.float32), done=jnp.zeros((B,), bool),
        target=jnp.broadcast_to(flat_index(scenario.start, lay.shape).astype(jnp.int32), (B,)),
        n_full=jnp.zeros((B, max(len(lay.slots), 1)), jnp.int32),
        post_tv=jnp.full((B, N, Hc), 1.0 / N, jnp.float32), U_tv=jnp.ones((B, Hc), jnp.float32),
        O_tv=jnp.full((B, Hc), 0.5, jnp.float32),
        LS=initial_ls(tables.qS, V if lay.full else 0),
    )


# ============================================================================ stages

def sense(table, scenario, params, keys, j, z, s: WindowState):
    """Stage 1: sample at each trial's target, coverage and the stop rule (j (B,): each trial's
    touch index).

    Returns (state, ec (B, 2), ll (B, N), active (B,))."""
    touch = jax.vmap(partial(_touch_common, table, scenario))
    ec, ll, l, gamma, n_cov, covered, done, active = touch(
        params, keys, j, s.target, s.l, s.gamma, s.done, s.n_cov, s.covered, z)
    return dataclasses.replace(s, l=l, gamma=gamma, n_cov=n_cov, covered=covered, done=done), ec, ll, active


def update(lay: WindowLayout, task, near, p, nU, v, j, ll, s: WindowState):
    """Stage 2, one trial: the touched voxel's posterior, U, Ω; the fill; the tile bounds.
    `near` (unbatched, under a `Cell.u_far`): the batch's touches change Ω only near them
    (`umap.near_touch`).

    Returns (state, Ŝ, far): Ŝ a bound on S per tile, flat (n_tiles,); under `lay.u_cell`,
    far = (v's first visit, posterior, Ω and U) for `umap.touched_cells`, else None."""
    shape, H = lay.shape, lay.horizon
    Z = shape[2]
    pwa = jnp.asarray(lay.pw, jnp.int32)
    tv = jnp.minimum(s.tfirst[v], j)              # v's first visit: its log-likelihood slot
    tfirst = s.tfirst.at[v].set(tv)
    row = s.loglik[tv] + ll
    lp = per.normalize(row)
    Uv, Ov = tar.uncertainty(lp), tar.omega(lp, task[0], task[1])
    loglik = s.loglik.at[tv].set(row)
    xyz = unflatten(v, shape)
    cell, oc = lay.cell, lay.omega_cell
    own, nmax, nmin, LUp, far = s.own, s.nmax, s.nmin, s.LU, None
    pv = jnp.exp(lp)
    if cell is None:
        LUv = tar.log_beta(Uv, p.beta_U_a, p.beta_U_b, nU)
        if not (lay.u_reach or lay.u_owner) and lay.u_cell is None:   # else with its reach or cell
            LUp = LUp.at[flat_index(xyz + pwa, lay.Psh)].set(LUv)       # (`reach_update`, `umap`, below)
    else:   # the cell-wise readings keep v's posterior, Ω and U by first visit (`cells.owned`)
        s = dataclasses.replace(s, post_tv=s.post_tv.at[:, tv].set(pv), U_tv=s.U_tv.at[tv].set(Uv),
                                O_tv=s.O_tv.at[tv].set(Ov))
    if lay.nearest:
        d2 = sq_dists(lay, xyz)
        new = d2 * H + tv
        own = jnp.minimum(own, new)                   # d²·H + first visit: the smallest owns
        mine = own == new                             # claimed: nearer, or v's own cell
        if oc is None:
            # under `fill_rows` the mask laid out as the fill is (`target.pad_rows`)
            fill = jnp.where(tar.pad_rows(mine.reshape(-1), shape[1]) if lay.fill_rows else mine, Ov, s.fill)
            if not lay.full:
                nmax, nmin = widen_tile_bounds(s.nmax, nmin, s.nkey, *lay.halos, xyz, tv, H, Ov, j == 0)
        else:                                         # Ω varies over the cell: by d²
            def grid():
                om = oc.omega(at_v(pv, Ov, Uv, d2.reshape(-1).astype(jnp.float32)), p, task)
                return jnp.where(mine, om.reshape(d2.shape), s.fill)

            def window():   # Ω at d² ≥ u_far is its value at ∞, the same whatever the owner
                start, W, d2w = window_of(lay, xyz)
                om = oc.omega(at_v(pv, Ov, Uv, d2w.reshape(-1).astype(jnp.float32)), p, task).reshape(W)
                f, m = s.fill.reshape(shape), mine.reshape(shape)
                old = jax.lax.dynamic_slice(f, start, W)
                new = jnp.where(jax.lax.dynamic_slice(m, start, W), om, old)
                return jax.lax.dynamic_update_slice(f, new, start).reshape(s.fill.shape)

            fill = grid() if near is None else jax.lax.cond(near, window, grid)
            if not lay.full:
                d0 = box_sq_distance(*lay.halos, xyz).astype(jnp.float32)
                lo, hi = hull(lambda c: oc.omega(c, p, task), d0, pv, Ov, Uv)
                nmax, nmin = widen_tile_bounds(s.nmax, nmin, s.nkey, *lay.halos, xyz, tv, H, hi, j == 0, lo)
        if lay.u_owner:                               # v's U over its whole cell
            LUp = write_cell(lay, LUp, mine, jnp.broadcast_to(LUv, mine.shape))
        S_hat = nmax - nmin
        if lay.u_reach:
            LUp, reach_t = reach_update(lay, xyz, tv, own, LUv, LUp)
        if lay.u_cell is not None:      # its cell and the tile maxima follow at batch level (`step`)
            far = (tv, pv, Ov, Uv)
    else:
        fill = s.fill.at[xyz[0], xyz[1] * Z + xyz[2]].set(Ov)
        nmax = raise_tile_max_saliency(s.nmax, fill.reshape(shape), xyz)
        S_hat = nmax
    if lay.u_cell is not None or lay.full:
        LU_t = s.LU_t
    elif cell is None:
        tsh = jnp.asarray(lay.tsh)
        ti = xyz // tsh                               # v's tile
        blk = jax.lax.dynamic_slice(LUp.reshape(lay.Psh), ti * tsh + pwa, lay.tsh)
        t_axes = [i for i in range(3) if lay.T[i] > 1]
        LU_t = s.LU_t
        if lay.u_reach and t_axes:        # the reach's voxels in other tiles raise their tile's max
            tw, vals = reach_t
            LU_t = LU_t.at[tuple(tw[:, i] for i in t_axes)].max(vals)
        LU_t = LU_t.at[tuple(ti[i] for i in t_axes)].set(jnp.max(blk))
    else:   # every tile v's cell may reach: raised to the sup of log P(U|O) over the cell's U there
        d0 = box_sq_distance(*lay.tiles, xyz)
        maybe = d0 * H + tv <= s.nkey.reshape(-1)     # nkey: a tile's and its neighbours' max key
        lo, hi = hull(lambda c: cell.U(c, p), d0.astype(jnp.float32), pv, Ov, Uv)
        sup = log_beta_sup_on(lo, hi, p.beta_U_a, p.beta_U_b, nU)
        old = s.LU_t.reshape(-1)
        LU_t = jnp.where(j == 0, sup, jnp.where(maybe, jnp.maximum(old, sup), old)).reshape(s.LU_t.shape)
    s = dataclasses.replace(s, loglik=loglik, LU=LUp, LU_t=LU_t, fill=fill, own=own, tfirst=tfirst,
                            nmax=nmax, nmin=nmin)
    return s, jnp.clip(S_hat.reshape(-1), 0.0, 1.0), far


def reach_update(lay: WindowLayout, xyz, tv, own, LUv, LUp):
    """Under a reading with `Cell.u_reach` (one trial): the touched voxel and the voxels within
    its reach that it owns (key d²·H + tv) take its log P(U|O), LUv, in one scatter of one
    value (written by two ops, XLA computed LUv twice and the copies could differ in the last
    bit, which parts exact ties of the score that the generic kernel keeps).

    Returns (LUp, (their tiles (n, 3), LUv where owned else −∞)): no other voxel's U changed,
    since a voxel the touch takes from another owner is nearer to it than to that one."""
    shape, H = lay.shape, lay.horizon
    hi = jnp.asarray(shape, jnp.int32) - 1
    off = np.concatenate([np.zeros((1, 3), np.int32), reach_offsets(lay.u_reach, lay.two_d)])  # v first
    w = xyz[None, :] + jnp.asarray(off)                                     # (n, 3)
    ok = jnp.all((w >= 0) & (w <= hi), axis=1)
    wc = jnp.clip(w, 0, hi)
    d2 = np.sum(off**2, axis=1).astype(np.int32)
    mine = ok & (own.reshape(-1)[flat_index(wc, shape)] == jnp.asarray(d2) * H + tv)
    pidx = flat_index(wc + jnp.asarray(lay.pw, jnp.int32), lay.Psh)
    vals = jnp.broadcast_to(LUv, mine.shape)
    LUp = LUp.at[jnp.where(mine, pidx, LUp.shape[0])].set(vals, mode="drop")
    return LUp, (wc // jnp.asarray(lay.tsh), jnp.where(mine, vals, -jnp.inf))


def tile_bound(tables: WindowTables, s: WindowState, S_hat):
    """Stage 3: R̂ (B, n_tiles), the tiles' max log P(U|O) + sup log P(S|O,T) on [0, Ŝ]."""
    B = s.LU_t.shape[0]
    return s.LU_t.reshape(B, -1) + jnp.take_along_axis(tables.S_sup, sup_bin(S_hat), axis=1)


def search_window(lay: WindowLayout, L: WindowLevel, S_b1, q, v, LIw, LIs, LUp, R_hat, fill, cx=None):
    """Stage 4, one window level, K trials: each one's best window voxel and whether it is proved.

    Args (leading axis K): q P(S|O,T)'s (a, b, betaln); v ô; LIw log P(I|O) of the window's
    outputs; LIs its suffix max by d²; LUp padded log P(U|O); R_hat the tile bounds; fill Ω;
    cx, under a cell-wise reading, what `cell_lu` reads (log P(U|O) is evaluated in the window).
    """
    X, Y, Z = lay.shape
    V, two_d, sd = lay.V, lay.two_d, len(L.Wb)
    K = v.shape[0]
    xyz = unflatten(v, lay.shape)                                            # (K, 3)
    cl = [jnp.clip(xyz[:, i, None] + jnp.arange(L.Wb[i]) - L.rr[i] - 1, 0, lay.shape[i] - 1)
          for i in range(sd)]                                                # edge replication
    gi = (cl[0] * Y)[:, :, None] + cl[1][:, None, :]
    if not two_d:
        gi = gi[..., None] * Z + cl[2][:, None, None, :]
    # v ≥ 0 always, but XLA cannot know it: the materialising conditional stays
    F = _materialize(jnp.take_along_axis(fill.reshape(K, V), gi.reshape(K, -1), axis=1), v[0] >= 0)
    if cx is None:
        # log P(U|O) of the block's interior rows (every column: the flat positions line up)
        start = [xyz[:, i] + (1 if i == 0 else 0) + L.ext[i] for i in range(3)]
        LUb = jax.vmap(lambda m, *s0: jax.lax.dynamic_slice(m.reshape(lay.Psh), s0, L.lsz))(LUp, *start)
        LUw = LUb.reshape(K, -1)[:, L.lo: L.lo + L.n_out]
    else:   # evaluated at the outputs' voxels from their owners; −∞ off the grid
        o0 = sum(L.st)
        inside = [(xyz[:, i, None] + jnp.arange(L.Wb[i]) - L.rr[i] - 1 >= 0)
                  & (xyz[:, i, None] + jnp.arange(L.Wb[i]) - L.rr[i] - 1 < lay.shape[i]) for i in range(sd)]
        ok = inside[0][:, :, None] & inside[1][:, None, :]
        if not two_d:
            ok = ok[..., None] & inside[2][:, None, None, :]
        ok = ok.reshape(K, -1)[:, o0: o0 + L.n_out]
        gout = gi.reshape(K, -1)[:, o0: o0 + L.n_out]
        # in buffers of its own: the gathers fused into the score's loop ran as scalar code
        LUw = _materialize(jnp.where(ok, cell_lu(lay, cx, gout), -jnp.inf), v[0] >= 0)
    score = LIw + LUw + log_S(tar.saliency_of_flat(F, L.st), q, S_b1)
    best = jnp.max(score, axis=1, keepdims=True)
    tied = score == best
    nxt = jnp.min(jnp.where(tied, v[:, None] + L.voff, V), axis=1).astype(jnp.int32)
    if L.d2_out is None:
        proved = jnp.ones((K,), bool)
    else:   # every tile with voxels outside the window
        tlo, thi = lay.tiles
        rra, c = jnp.asarray(L.rr), xyz[:, None]
        inside = jnp.all((tlo >= c - rra) & (thi <= c + rra), axis=-1)
        d2t = jnp.maximum(box_sq_distance(tlo, thi, c), L.d2_out)
        bound = jnp.max(jnp.where(inside, -jnp.inf, jnp.take_along_axis(LIs, lay.at[d2t], axis=1) + R_hat), axis=1)
        proved = best[:, 0] > bound + PROOF_MARGIN
    if lay.config.tie == "random":
        proved = proved & (jnp.sum(tied, axis=1) == 1)
    return nxt, proved


def cell_lu(lay: WindowLayout, cx, voxels):
    """log P(U|O) under a cell-wise reading at flat voxels (K, n), K trials: from each voxel's
    ownership key and its owner's rows (`cells.owned`); cx = (params, betaln of P(U|O), own,
    post_tv, U_tv, O_tv), each with the leading axis K."""
    p, nU, own, post_tv, U_tv, O_tv = cx
    K = voxels.shape[0]
    keys = jnp.take_along_axis(own.reshape(K, lay.V), voxels, axis=1)
    # the owners' rows gathered at batch level, in buffers of their own (`_materialize`): fused
    # into the entropy's loop they ran as scalar code
    c = _materialize(owned(keys, lay.horizon, post_tv, U_tv, O_tv), voxels[0, 0] >= 0)
    # U too: log P(U|O) reads it in several places, and XLA recomputed the entropy at each
    U = _materialize(jax.vmap(lay.cell.U)(c, p), voxels[0, 0] >= 0)
    return tar.log_beta(U, p.beta_U_a[:, None], p.beta_U_b[:, None], nU[:, None])


def search_full_batch(lay: WindowLayout, q, keys, j, v, LIall, LUp, fill, cx=None):
    """`search_full` of K trials. Its maps come first, at batch level and each in buffers of its
    own (`_materialize`): log P(I|O) gathered by d², log P(U|O) (sliced from the map, or under a
    cell-wise reading evaluated by `cell_lu`), and S. Fused into the score's loop, their gathers
    ran as scalar code (inside the vmap, under a cell-wise reading, 0.9–1.5 k touches/s with
    every touch on the full grid)."""
    K, shape = v.shape[0], lay.shape
    ready = v[0] >= 0

    LI = _materialize(jax.vmap(lambda v, L: L[sq_dists(lay, unflatten(v, shape)).reshape(-1)])(v, LIall), ready)
    if cx is None:
        LU = _materialize(jax.vmap(lambda m: interior(lay, m).reshape(-1))(LUp), ready)
    else:
        LU = _materialize(cell_lu(lay, cx, jnp.broadcast_to(jnp.arange(lay.V, dtype=jnp.int32), (K, lay.V))), ready)
    S = _materialize(jax.vmap(lambda f: tar.saliency(f.reshape(shape)).reshape(-1))(fill), ready)
    return jax.vmap(partial(search_full, lay))(q, keys, j, LI, LU, S)


def search_full(lay: WindowLayout, q, key, j, LI, LU, S):
    """The last resort, one trial: the argmax over the whole grid (as `incremental.trial`) of its
    maps log P(I|O), log P(U|O) and S (V,) (`search_full_batch`)."""
    score = LI + LU + tar.log_beta(S, *q)
    return _select(score, lay.config, key, j), jnp.bool_(True)


def refine(fn, args, nxt, bad, K):
    """Re-select the `bad` trials with `fn` (batched over its args), K at a time in slots, or
    all B at once where more than `pool.ALL_AT_ONCE` of them are bad (`pool.k_or_all`).

    Returns the new targets and which of them `fn` did not prove either. A loop over slot
    batches (none when no trial is bad) keeps one compiled copy of `fn` per batch size.
    """
    def some(c, ids):
        nxt, still = c
        got, ok = fn(*jax.tree_util.tree_map(lambda x: jnp.take(x, ids, axis=0, mode="clip"), args))
        return nxt.at[ids].set(got, mode="drop"), still.at[ids].set(~ok, mode="drop")

    def every(c):
        got, ok = fn(*args)
        return jnp.where(bad, got, c[0]), bad & ~ok

    init = (nxt, jnp.zeros_like(bad))
    if K >= bad.shape[0]:
        return every(init)
    return k_or_all(bad, K, some, every, init)


def cell_args(lay: WindowLayout, params, tables: WindowTables, s: WindowState):
    """What `cell_lu` reads, batched (None unless the reading is cell-wise)."""
    if lay.cell is None:
        return None
    return (params, tables.nU, s.own, s.post_tv, s.U_tv, s.O_tv)


def select(lay: WindowLayout, tables: WindowTables, S_b1, params, keys, j, s: WindowState, S_hat):
    """Stages 3–4: the next target of every trial, proved; returns (targets (B,), passed (B, levels)).
    S_b1: P(S|O,T)'s b is 1 for every trial of the run (`log_S`)."""
    v = s.target
    with jax.named_scope("tile_bound"):
        R_hat = tile_bound(tables, s, S_hat)
    qS, cx = tables.qS, cell_args(lay, params, tables, s)
    with jax.named_scope("search_window"):
        nxt, proved = search_window(lay, lay.levels[0], S_b1, qS, v, tables.LI_wins[0],
                                    tables.LI_sup, s.LU, R_hat, s.fill, cx)
    bad = ~proved & ~s.done             # a stopped trial's next target is never touched
    passed = []
    with jax.named_scope("refine"):
        nxt, bad, passed = _refine_levels(lay, tables, S_b1, keys, j, s, R_hat, nxt, bad, cx)
    return nxt, (jnp.stack(passed, -1).astype(jnp.int32) if passed else 0)


def _refine_levels(lay, tables, S_b1, keys, j, s, R_hat, nxt, bad, cx):
    """The wider window levels and the full grid, for the trials not proved yet."""
    qS, v, passed = tables.qS, s.target, []
    for i in range(1, len(lay.levels)):
        passed.append(bad)
        nxt, bad = refine(partial(search_window, lay, lay.levels[i], S_b1),
                          (qS, v, tables.LI_wins[i], tables.LI_sup, s.LU, R_hat, s.fill, cx), nxt, bad,
                          lay.slots[i - 1])
    if not lay.wide_enough:
        passed.append(bad)
        full = partial(search_full_batch, lay)
        nxt, bad = refine(full, (qS, keys, j, v, tables.LI_all, s.LU, s.fill, cx), nxt, bad, lay.slots[-1])
    return nxt, bad, passed


def step(lay: WindowLayout, table, scenario, params, tables: WindowTables, S_b1, keys, s: WindowState, j, z):
    """One touch of every trial (j (B,): each one's touch index, z (B, 2) its draws): sense,
    update, select. Returns (state, (ô, the samples, whether the touch happened)) for the trace."""
    v = s.target
    # the named scopes only label the compiled kernels (bench/profile_kernel.py groups by them)
    with jax.named_scope("sense"):
        s, ec, ll, active = sense(table, scenario, params, keys, j, z, s)
    with jax.named_scope("update"):
        old = s.fill
        near = None if lay.u_cell is None else near_touch(lay, params, j)
        s, S_hat, far = jax.vmap(partial(update, lay, scenario.task, near))(params, tables.nU, v, j, ll, s)
        if lay.u_cell is not None:      # the touched cells, then the exact tile maxima
            LU = touched_cells(lay, near, params, tables.nU, v, *far, s.own, s.LU)
            s = dataclasses.replace(s, LU=LU)
            if not lay.full:
                s = dataclasses.replace(s, LU_t=tile_max(lay, LU).astype(s.LU_t.dtype))
        if lay.full:                    # log P(S|O,T) where the touch changed S
            s = dataclasses.replace(s, LS=refresh(lay, tables.qS, S_b1, v, old, s.fill, s.LS, near))
    if lay.full:
        with jax.named_scope("search_full"):
            nxt = search_all(lay, keys, j, v, tables.LI_tab, s.LU, s.LS, li_apart=lay.u_cell is None)
        passed = (~s.done)[:, None].astype(jnp.int32)
    else:
        nxt, passed = select(lay, tables, S_b1, params, keys, j, s, S_hat)
    s = dataclasses.replace(s, target=nxt, n_full=s.n_full + passed)
    return s, (v, ec, active)


def block_start(lay: WindowLayout, params, tables: WindowTables, s: WindowState) -> WindowState:
    """Before each scan block: the tile bounds made exact (under `nearest` the max and min of Ω
    and the max ownership key over each tile and its neighbours, and under a cell-wise reading the
    tile max of log P(U|O); under `prior` the tile max of S)."""
    with jax.named_scope("block_start"):
        return s if lay.full else _exact_bounds(lay, params, tables, s)


def _exact_bounds(lay: WindowLayout, params, tables: WindowTables, s: WindowState) -> WindowState:
    shape = lay.shape
    if not lay.nearest:
        S = jax.vmap(lambda f: tiles_of(tar.saliency(f.reshape(shape)), jnp.max, shape))(s.fill)
        return dataclasses.replace(s, nmax=S)
    tm = jax.vmap(lambda f, o: (with_neighbours(tiles_of(f, jnp.max, shape), jnp.maximum),
                                with_neighbours(tiles_of(f, jnp.min, shape), jnp.minimum),
                                with_neighbours(tiles_of(o, jnp.max, shape), jnp.maximum)))
    nmax, nmin, nkey = tm(s.fill, s.own)
    s = dataclasses.replace(s, nmax=nmax, nmin=nmin, nkey=nkey)
    if lay.cell is not None:   # before the first touch no voxel has an owner: U = 1 everywhere
        B = s.own.shape[0]
        LU = cell_lu(lay, cell_args(lay, params, tables, s), jnp.broadcast_to(jnp.arange(lay.V, dtype=jnp.int32), (B, lay.V)))
        LU = jnp.where(s.own.reshape(B, -1) == jnp.iinfo(jnp.int32).max, tables.LU_one[:, None], LU)
        s = dataclasses.replace(s, LU_t=jax.vmap(lambda m: tiles_of(m, jnp.max, shape))(LU).astype(s.LU_t.dtype))
    return s


# ============================================================================ the kernel

#: Slots per device by default (`pool.run_pool`): each holds one trial, and a slot whose trial
#: stopped takes the next one at the end of the scan block (the measurements behind the number:
#: docs/performance.md).
SLOTS = 64


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class WindowSlots:
    """The pool's slots: each one's trial state, per-trial tables, parameters (as one float32
    row) and key, with a leading (B,) axis."""

    s: WindowState
    t: WindowTables
    p: jax.Array
    key: jax.Array

    @property
    def done(self):
        return self.s.done


def trials_window(table: MaterialTable, scenario: Scenario, params: ExploreParams, keys: jax.Array,
                  config: ExploreConfig = ExploreConfig(), trace: bool = False,
                  radii: tuple | None = None, slots: int | None = None) -> TrialResult:
    """A batch of trials, argmax searched in windows around ô and proved (the engine).

    The n trials run through `slots` slots (`pool.run_pool`): a slot whose trial stopped takes the
    next at the end of its scan block, so that few steps go to trials that already stopped. The
    trials do not depend on the slots (each is stepped with its own touch index; tested).

    Args:
      params: ExploreParams with leaves of shape (n,); keys: (n,) trial keys.
      radii: window half-widths, level by level, increasing (static; default
        `levels.default_radii(config)`).
      slots: trials stepped at once (default `SLOTS`, at most n).

    Returns:
      TrialResult with a leading trial axis (n,); `n_full` (n, levels) counts the touches that
      went past each window level (the last column: to the full grid).
    """
    n, N = keys.shape[0], table.n
    B = min(SLOTS if slots is None else max(1, int(slots)), n)
    lay = window_layout(scenario.shape, config, B, radii)
    # P(S|O,T)'s b = 1 for every trial (`log_S`'s conditional), decided for the run, not the slot
    S_b1 = jnp.all(params.beta_S_b == 1.0)
    ptab, params_of = param_table(params)

    def fresh(rows):
        """Tables and a fresh state for trials with parameter rows `rows` (K, P)."""
        t = window_tables(lay, params_of(rows))
        return t, init_state(dataclasses.replace(lay, B=rows.shape[0]), scenario, t, N)

    with jax.named_scope("setup"):
        t0, s0 = jax.eval_shape(fresh, ptab[:B])
        # every slot starts empty (done): the first refill loads it, tables and all
        init = WindowSlots(s=dataclasses.replace(jax.tree_util.tree_map(lambda a: jnp.zeros(a.shape, a.dtype), s0),
                                                 done=jnp.ones((B,), bool)),
                           t=jax.tree_util.tree_map(lambda a: jnp.zeros(a.shape, a.dtype), t0),
                           p=jnp.zeros((B, ptab.shape[1]), jnp.float32), key=jnp.broadcast_to(keys[0], (B,)))
    K = max(1, B // 8)              # slots loaded at once (the loop runs again while more are due)

    def load(sl: WindowSlots, tid, mask):
        """Slots where `mask` start trial `tid`: its key, parameters, tables and a fresh state,
        computed for the loaded slots only, K at a time."""
        sl = dataclasses.replace(sl, p=put(mask, ptab[tid], sl.p), key=put(mask, keys[tid], sl.key))

        def some(sl, ids):
            t, s = fresh(jnp.take(sl.p, ids, axis=0, mode="clip"))

            def set_rows(old, new):
                return old.at[ids].set(new, mode="drop")

            return dataclasses.replace(sl, s=jax.tree_util.tree_map(set_rows, sl.s, s),
                                       t=jax.tree_util.tree_map(set_rows, sl.t, t))

        with jax.named_scope("setup"):
            return k_at_a_time(mask, K, some, sl)

    def result(sl: WindowSlots):
        return {"l": sl.s.l, "gamma": sl.s.gamma, "n_cov": sl.s.n_cov, "n_full": sl.s.n_full}

    def start(sl: WindowSlots):
        return dataclasses.replace(sl, s=block_start(lay, params_of(sl.p), sl.t, sl.s))

    def normals(sl: WindowSlots, j):
        """A scan block's draws (BLOCK, B, 2), in one batched call rather than one per touch."""
        return jax.vmap(lambda k: jax.vmap(touch_normals)(sl.key, j + k))(jnp.arange(BLOCK, dtype=jnp.int32))

    def one(sl: WindowSlots, j, i, z):
        s, ys = step(lay, table, scenario, params_of(sl.p), sl.t, S_b1, sl.key, sl.s, j, z)
        return dataclasses.replace(sl, s=s), (ys if trace else None)

    out, ys = run_pool(one, load, result, init, n, B, config.horizon, trace, block_start=start,
                       block_inputs=normals)
    res = _finish(scenario, out["l"], out["gamma"], out["n_cov"], ys, params, trace)
    return dataclasses.replace(res, n_full=out["n_full"])
