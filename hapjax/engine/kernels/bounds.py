"""The window kernel's per-tile bounds: tiles of the grid, upper bounds on log P(U|O) + log P(S|O,T)
over each tile, kept exact once per scan block and widened or raised per touch.

The window proof (docs/performance.md) needs, per tile, a cheap upper bound on the score's U
and S terms. Under `nearest` S ≤ max Ω − min Ω over a voxel's 3×3×3 neighbourhood, so the range
of Ω over a tile and its neighbour tiles bounds S there; under `prior` the tile max of S itself."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from hapjax.engine.kernels.common import flat_index
from hapjax.model import target as tar


def _tile_shape(shape):
    """Tile side per axis: the smallest divisor of the axis with at most 8 tiles along it."""
    return tuple(min(d for d in range(1, s + 1) if s % d == 0 and s // d <= 8) for s in shape)


def log_beta_sup(s, a, b, log_density=tar.log_beta, log_norm=None, lo=0.0):
    """max of `log_density(x, a, b)` (`target.log_beta`) over x ∈ [lo, s] ⊂ [0, 1] (for a proof).

    (a−1) log x + (b−1) log(1−x) has at most one critical point, x* = (a−1)/(a+b−2), so the
    maximum over an interval is at one of its ends or at x* when x* lies in it. The terms at lo
    and x* take the shape of a and b (one per trial), the one at s that of s. `log_norm`:
    betaln(a, b), passed on to `log_density`.
    """
    xs = jnp.where(a + b != 2.0, (a - 1.0) / jnp.where(a + b != 2.0, a + b - 2.0, 1.0), 0.0)
    at_xs = jnp.where((xs >= lo) & (xs <= s), log_density(jnp.clip(xs, 0.0, 1.0), a, b, log_norm), -jnp.inf)
    return jnp.maximum(jnp.maximum(log_density(jnp.zeros_like(xs) + lo, a, b, log_norm),
                                   log_density(s, a, b, log_norm)), at_xs)


#: Bins of the per-trial table of sup log P(S|O,T) on [0, k/S_BINS] that the tile bounds read
#: (a power of two, so that Ŝ·S_BINS is exact in float32).
S_BINS = 1024


def sup_bin(s, bins=S_BINS):
    """The table bin k of s ∈ [0, 1]: 0 for s = 0 (a tile whose Ω is constant: there the table
    is exact), else the smallest grid point k/bins above s (or 1). sup_{[0, s]} is nondecreasing
    in s, so the table's value at bin k bounds the sup on [0, s]."""
    k = jnp.minimum(jnp.floor(s * bins).astype(jnp.int32) + 1, bins)
    return jnp.where(s > 0.0, k, 0)


def _tile_grid(shape):
    """(tile side per axis, tiles per axis) of the windowed kernel's tiles."""
    tsh = _tile_shape(shape)
    return tsh, tuple(s // t for s, t in zip(shape, tsh))


def tile_boxes(shape, halo: bool = False):
    """The windowed kernel's tiles (`_tile_shape`): lowest and highest voxel of each, (n_tiles, 3)
    int32 in C order of the tile grid, and the tile grid's shape per axis. `halo`: the box of each
    tile together with its neighbour tiles (one tile further on every side, inside the grid)."""
    tsh, T = _tile_grid(shape)
    tsh = np.asarray(tsh)
    lo = np.stack(np.meshgrid(*(np.arange(n) * t for n, t in zip(T, tsh)), indexing="ij"), -1).reshape(-1, 3)
    hi = lo + tsh - 1
    if halo:
        lo, hi = np.maximum(lo - tsh, 0), np.minimum(hi + tsh, np.asarray(shape) - 1)
    return jnp.asarray(lo, jnp.int32), jnp.asarray(hi, jnp.int32), T


def box_sq_distance(lo, hi, xyz):
    """Squared distance from voxel xyz to the nearest voxel of each box [lo, hi] (n, 3): int."""
    gap = jnp.maximum(jnp.maximum(lo - xyz, xyz - hi), 0)
    return jnp.sum(gap * gap, axis=-1)


def widen_tile_bounds(tmax, tmin, tkey, tlo, thi, xyz, tv, H, Ov, first, Ov_lo=None):
    """The `nearest` fill's bounds on max and min Ω over boxes of voxels (tlo, thi: (n, 3)), after
    voxel xyz (first visited at touch tv, Ω now Ov) claimed its cells; tmax, tmin, tkey: (n,) or
    a tile grid.

    A cell c changes only if its new key d²(c, xyz)·H + tv is not above its owner's (`own`);
    every key in a box is at most `tkey`, the box's max key when the bounds were last exact
    (keys only fall). So a box whose nearest cell's key exceeds tkey is untouched, and the others
    widen by Ov. `first`: the trial's first touch, which claims every cell (exact bounds).
    Where the claimed cells' Ω varies (`readings.Cell.omega`), Ov and Ov_lo are (n,): the
    highest and lowest Ω a claimed cell of each box can take (`cells.hull`).
    """
    maybe = (box_sq_distance(tlo, thi, xyz) * H + tv <= tkey.reshape(-1)).reshape(tmax.shape)
    hi = jnp.reshape(Ov, tmax.shape) if jnp.ndim(Ov) else Ov
    lo = hi if Ov_lo is None else (jnp.reshape(Ov_lo, tmax.shape) if jnp.ndim(Ov_lo) else Ov_lo)
    tmax = jnp.where(first, hi, jnp.where(maybe, jnp.maximum(tmax, hi), tmax))
    tmin = jnp.where(first, lo, jnp.where(maybe, jnp.minimum(tmin, lo), tmin))
    return tmax, tmin


def raise_tile_max_saliency(tmax, omega_map, xyz):
    """Per-tile bounds on max S (eq:ssDetermination) after the Ω map changed at voxel xyz only.

    S then changes only within Chebyshev distance 1 of xyz. Its new values there come from the
    5-voxel patch around xyz (clamped coordinates: the map's edge replication) and raise the
    bounds of the tiles they fall in; a value that fell leaves its tile's bound stale (still an
    upper bound). tmax: (n_tiles,) or the tile grid (`tile_boxes`), omega_map: (X, Y, Z).
    """
    shape = omega_map.shape
    tsh, T = _tile_grid(shape)
    sd = 2 if shape[2] == 1 else 3
    cl = [jnp.clip(xyz[i] + jnp.arange(-2, 3), 0, shape[i] - 1) for i in range(sd)]
    if sd == 2:
        patch = omega_map[cl[0][:, None], cl[1][None, :], 0]
    else:
        patch = omega_map[cl[0][:, None, None], cl[1][None, :, None], cl[2][None, None, :]]
    S_loc = tar.saliency_of_padded(patch, sd)                       # (3, 3) or (3, 3, 3)
    # the cells whose S changed, in S_loc's order (z only when the grid has a z extent)
    cells = jnp.stack(jnp.meshgrid(*(xyz[i] + jnp.arange(-1, 2) if i < sd else xyz[i:i + 1]
                                     for i in range(3)), indexing="ij"), -1).reshape(-1, 3)
    hi = jnp.asarray(shape) - 1
    ok = jnp.all((cells >= 0) & (cells <= hi), axis=-1)               # in the grid
    tid = flat_index(jnp.clip(cells, 0, hi) // jnp.asarray(tsh), T)   # their tiles
    up = tmax.reshape(-1).at[tid].max(jnp.where(ok, S_loc.reshape(-1), 0.0))
    return up.reshape(tmax.shape)


def tiles_of(m, red, shape):
    """Per-tile reduction `red` (jnp.max or jnp.min) of a map with the grid's V voxels (any
    layout): shape `tile_axes(shape)[1]`. Axes with one tile are dropped (XLA:CPU vectorises
    along the minor axis only)."""
    tsh, T = _tile_grid(shape)
    t_axes = tile_axes(shape)[0]
    dims = [q for i in range(3) for q in (T[i], tsh[i])]
    keep = [k for k, q in enumerate(dims) if q > 1 or (k % 2 == 0 and k // 2 in t_axes)]
    inner = tuple(n for n, k in enumerate(keep) if k % 2 == 1)
    return red(m.reshape([dims[k] for k in keep]), axis=inner)


def tile_axes(shape):
    """The axes with more than one tile, and the tile grid's shape along them (`tiles_of`)."""
    _, T = _tile_grid(shape)
    t_axes = [i for i in range(3) if T[i] > 1]
    return t_axes, tuple(T[i] for i in t_axes)


def with_neighbours(t, red):
    """Each tile's reduction (jnp.maximum or jnp.minimum) together with its neighbour tiles'.

    Padded with red's identity (∓∞, or the integer extremes) rather than by edge replication:
    the same values (a tile is its own neighbour), but XLA:CPU emits an edge pad as scalar code.
    """
    if jnp.issubdtype(t.dtype, jnp.integer):
        info = jnp.iinfo(t.dtype)
        ident = info.min if red is jnp.maximum else info.max
    else:
        ident = -jnp.inf if red is jnp.maximum else jnp.inf
    for ax in range(t.ndim):
        n = t.shape[ax]
        q = jnp.pad(t, [(1, 1) if i == ax else (0, 0) for i in range(t.ndim)], constant_values=ident)
        t = red(red(jax.lax.slice_in_dim(q, 0, n, axis=ax), jax.lax.slice_in_dim(q, 1, n + 1, axis=ax)),
                jax.lax.slice_in_dim(q, 2, n + 2, axis=ax))
    return t
