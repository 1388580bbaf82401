"""The window kernel's cell-wise readings (`readings.Cell`): U evaluated where it is scored, from
each voxel's ownership key, and the bounds of a touched voxel's Voronoi cell over the tiles.

Under a cell-wise reading Ω and U of a voxel depend only on its owner (the nearest visited voxel,
earliest on ties) and its squared distance d² to it. The window kernel keeps, per trial, the
ownership key d²·H + t of every voxel (t the owner's first-visit touch) and, by first-visit
touch, each visited voxel's posterior, Ω and U: from these (`owned`) the kernel's `cell_lu`
evaluates log P(U|O) at any voxels — the window's, the grid's at a block start and at the
full-grid fallback — and nothing else is kept per voxel. A touch
changes the maps only in the toucher's cell, at distances ≥ the box distance d₀ of each tile;
a cell's values are monotone in d², so they lie between its values at d₀ and at d² = ∞
(`hull`), which widens the tile bounds.
"""

from __future__ import annotations

import jax.numpy as jnp

from hapjax.engine.kernels.bounds import log_beta_sup
from hapjax.model.readings import CellInputs

#: Slack of a hull (Ω and U are in [0, 1]). A map's float32 rounding is not monotone in d²: the
#: entropy of a near-uniform posterior, a sum of N terms near 0.23, wanders by about 1.2e-6
#: (tests/test_cells.py); 1e-5 holds it.
HULL_SLACK = 1e-5


def log_beta_sup_on(lo, hi, a, b, log_norm):
    """max of `target.log_beta(x, a, b)` over x ∈ [lo, hi] ⊂ [0, 1] (`bounds.log_beta_sup`)."""
    return log_beta_sup(hi, a, b, log_norm=log_norm, lo=lo)


def owned(own, H, post_tv, U_tv, O_tv):
    """CellInputs of voxels with ownership keys `own` (K, n), K trials: their owners' posterior
    (K, N, n), Ω and U (K, n), gathered by first-visit touch from post_tv (K, N, H'), material
    first (gathered along the minor axis: a (H', N) table gathered and transposed ran as scalar
    code), U_tv and O_tv (K, H'), and d² (K, n) float32. A key above every owner's (no owner
    yet, before the first touch) reads touch 0's rows; the caller masks it."""
    t = jnp.clip(own % H, 0, post_tv.shape[2] - 1)
    post = jnp.take_along_axis(post_tv, t[:, None, :], axis=2)
    return CellInputs(post=post, omega=jnp.take_along_axis(O_tv, t, axis=1),
                      U=jnp.take_along_axis(U_tv, t, axis=1), d2=(own // H).astype(jnp.float32))


def at_v(pv, Ov, Uv, d2):
    """CellInputs of voxels at squared distances d2 (n,) from the touched voxel, which owns them."""
    n = d2.shape[0]
    return CellInputs(post=jnp.broadcast_to(pv[:, None], (pv.shape[0], n)), omega=jnp.broadcast_to(Ov, (n,)),
                      U=jnp.broadcast_to(Uv, (n,)), d2=d2)


def hull(fn, d0, pv, Ov, Uv):
    """(lo, hi) of a cell map `fn(CellInputs) -> (n,)` over every d² ≥ d0 (n,): the hull of its
    values at d0 and at ∞ (the cell's maps are monotone in d², `readings.Cell`), widened by
    HULL_SLACK and kept in [0, 1]."""
    n = d0.shape[0]
    near = fn(at_v(pv, Ov, Uv, d0))
    far = fn(at_v(pv, Ov, Uv, jnp.full((1,), jnp.inf, jnp.float32)))
    lo = jnp.minimum(near, far) - HULL_SLACK
    hi = jnp.maximum(near, far) + HULL_SLACK
    return jnp.clip(lo, 0.0, 1.0).reshape(n), jnp.clip(hi, 0.0, 1.0).reshape(n)
