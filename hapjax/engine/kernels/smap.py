"""log P(S|O,T) as a map, and the argmax over the whole grid from the maps, for the readings whose
window proof fails (`readings.Cell.proof` False: `nearest-all`, `decay-omega`).

Their score is nearly flat away from ô but for log P(I|O), so the window's best rarely beats
the tile bounds; searching windows first costs more than it saves. The window kernel then keeps
every term of eq:equationMain but log P(I|O) as a map: log P(U|O) (a touch rewrites its cell,
`umap` or the fill's pass) and log P(S|O,T) here. A touch changes S only where the fill changed
and at their neighbours. Under a `Cell.u_far` (`decay-omega`), when every voxel so reached lies
in the (2·S_WINDOW + 1)-wide window around the touch (clipped into the grid), the Sobel and its
log-density are recomputed in that window alone (`window_ls`); a trial whose change reaches
farther has its whole map recomputed (`grid_ls`). A cell without that promise (`nearest-all`,
whose cell can be half the grid) has its whole map recomputed at every touch. The argmax then
reads the maps and log P(I|O), sliced around ô from a per-trial table by offset, over the grid
(`search_all`), summed in the order `window.search_full` and the generic kernel sum them, so the
trials are the generic kernel's, touch for touch (tested).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from hapjax.engine.kernels.common import _materialize, _select, unflatten
from hapjax.engine.kernels.levels import U_WINDOW, WindowLayout
from hapjax.engine.kernels.pool import k_or_all
from hapjax.model import target as tar

#: Half-width of the window whose S a touch recomputes: a `decay-omega` touch changes Ω only at
#: d² < u_far ≤ (U_WINDOW + 1)² from it (`umap.window_cells`), and S one voxel beyond.
S_WINDOW = U_WINDOW + 1


def log_S(x, q, S_b1):
    """log P(S|O,T) of x (K, …), q = (a, b, betaln(a, b)) each (K,): by `log_beta_b1` when b = 1
    for the whole batch. The conditional is also a fusion barrier that keeps the window's Sobel
    and log-density in kernels of their own (without it: slower, docs/performance.md)."""
    a_, b_, n_ = (t[:, None] for t in q)
    return jax.lax.cond(S_b1, lambda x: tar.log_beta_b1(x, a_, b_, n_),
                        lambda x: tar.log_beta(x, a_, b_, n_), x)


def initial_ls(q, V: int):
    """(K, V) log P(S|O,T) before the first touch: Ω is 0.5 everywhere, so S = 0."""
    return jnp.broadcast_to(tar.log_beta(jnp.float32(0.0), *q)[:, None], (q[0].shape[0], V))


def _grid(lay: WindowLayout):
    """The grid's shape as the maps are laid out here: z dropped on a one-voxel-thick grid (a
    minor axis of 1 kept XLA:CPU from vectorising the pad, the slices and the Sobel)."""
    return lay.shape[:2] if lay.two_d else lay.shape


def _window(lay: WindowLayout):
    return tuple(min(2 * S_WINDOW + 1, n) for n in _grid(lay))


def _starts(lay: WindowLayout, v):
    """(K, d) the first voxel of each trial's window around v (K,), clipped into the grid."""
    g = _grid(lay)
    W = jnp.asarray(_window(lay), jnp.int32)
    return jnp.clip(unflatten(v, lay.shape)[:, :len(g)] - S_WINDOW, 0, jnp.asarray(g, jnp.int32) - W)


def reaches_out(lay: WindowLayout, v, old, new):
    """(K,) whether a trial's touch at v changed the fill (old → new, (K, X, Y·Z)) at a voxel
    whose Sobel neighbourhood (itself and its neighbours, clipped into the grid) leaves the window."""
    K, g, W, start = v.shape[0], _grid(lay), _window(lay), _starts(lay, v)
    inside = None
    for i, n in enumerate(g):
        c = jnp.arange(n, dtype=jnp.int32)
        ok = ((jnp.maximum(c - 1, 0)[None, :] >= start[:, i, None])
              & (jnp.minimum(c + 1, n - 1)[None, :] <= start[:, i, None] + W[i] - 1))          # (K, n)
        ok = ok.reshape((K,) + tuple(n if k == i else 1 for k in range(len(g))))
        inside = ok if inside is None else inside & ok
    changed = (old != new).reshape((K,) + g)
    return jnp.any(changed & ~inside, axis=tuple(range(1, len(g) + 1)))


def window_ls(lay: WindowLayout, q, S_b1, v, fill, LS):
    """LS (K, V) with each trial's window around v recomputed from its fill (K, X, Y·Z): the
    window's Sobel, then its log-density."""
    K, g, W = v.shape[0], _grid(lay), _window(lay)
    start = _starts(lay, v)
    # the window and its halo: a block of W + 2 (at most the axis) sliced from the fill inside the
    # grid, edge-replicated by one voxel (so the block's voxels on the grid's faces see their
    # mirror, as in `target.saliency`), its Sobel, and of that the window (offset 0, 1 or 2 into
    # the block). The Sobel of a voxel inside the block reads its true neighbours: the window's
    # values are the whole grid's, bit for bit. (Padding the whole fill cost more than the Sobel.)
    Bk = tuple(min(w + 2, n) for w, n in zip(W, g))
    s1 = jnp.clip(start - 1, 0, jnp.asarray(g, jnp.int32) - jnp.asarray(Bk, jnp.int32))

    def one(f, s0, s1):
        blk = jnp.pad(jax.lax.dynamic_slice(f.reshape(g), s1, Bk), 1, mode="edge")
        return jax.lax.dynamic_slice(tar.saliency_of_padded(blk, len(g)), s0 - s1, W)

    S = jax.vmap(one)(fill, start, s1)
    LSw = log_S(S.reshape(K, -1), q, S_b1).reshape((K,) + W)
    return jax.vmap(lambda m, w, s0: jax.lax.dynamic_update_slice(m.reshape(g), w, s0).reshape(-1))(LS, LSw, start)


def grid_ls(lay: WindowLayout, q, S_b1, fill):
    """(K, V) log P(S|O,T) over the whole grid of each trial's fill (K, X, Y·Z), or under
    `lay.fill_rows` (K, (X + 2)·Y + 2) as `target.pad_rows` lays it out (no pad to make)."""
    if lay.fill_rows:
        S = jax.vmap(lambda f: tar.saliency_of_padded_rows(f, *lay.shape[:2]))(fill)
        return log_S(S, q, S_b1)
    S = jax.vmap(lambda f: tar.saliency(f.reshape(lay.shape)).reshape(-1))(fill)
    return log_S(S, q, S_b1)


def refresh(lay: WindowLayout, q, S_b1, v, old, fill, LS, near=None):
    """log P(S|O,T) (K, V) after a touch at v that turned the fill from `old` into `fill`: the
    window around v recomputed, and the whole map of each trial whose change reaches out of it,
    K // 8 trials at a time (or every trial at once where more than `pool.ALL_AT_ONCE` of
    them do: `pool.k_or_all`).
    `near` (`umap.near_touch`, under a `Cell.u_far`): the fill changed only within U_WINDOW of v,
    whose neighbours lie in the window, so no trial's change reaches out (not tested again).
    Without `near` (no `Cell.u_far`: `nearest-all`) every trial's whole map is recomputed: its
    changes left the window at most touches, and the window, the test and the whole map for those
    cost more than the whole map alone (docs/performance.md)."""
    if near is None:
        return grid_ls(lay, q, S_b1, fill)
    K = v.shape[0]
    far = jax.lax.cond(near, lambda: jnp.zeros((K,), bool), lambda: reaches_out(lay, v, old, fill))
    LS = window_ls(lay, q, S_b1, v, fill, LS)

    def some(LS, ids):
        q_, f_ = jax.tree_util.tree_map(lambda x: jnp.take(x, ids, axis=0, mode="clip"), (q, fill))
        return LS.at[ids].set(grid_ls(lay, q_, S_b1, f_), mode="drop")

    def every(LS):
        return jnp.where(far[:, None], grid_ls(lay, q, S_b1, fill), LS)

    return k_or_all(far, max(1, K // 8), some, every, LS)


def search_all(lay: WindowLayout, keys, j, v, LI_tab, LUp, LS, li_apart: bool = False):
    """The next target of K trials: the argmax over the whole grid of log P(I|O) (sliced around
    ô = v from its table by offset, LI_tab (K, 2X − 1, 2Y − 1[, 2Z − 1])) + log P(U|O) + log P(S|O,T),
    from the maps; LU padded (`WindowLayout.Psh`). `li_apart`: the slices of log P(I|O) in a
    buffer of their own before the sum (`common._materialize`), where the score's fusion then runs
    faster: with log P(S|O,T) made over the whole grid at every touch (`nearest-all`), not with
    its windows (`decay-omega`; docs/performance.md)."""
    g = _grid(lay)

    def li(v, T):     # entry u of the slice holds offset u − v (`common._window_at`)
        xyz = unflatten(v, lay.shape)
        return jax.lax.dynamic_slice(T, tuple(n - 1 - xyz[i] for i, n in enumerate(g)), g).reshape(-1)

    LI = jax.vmap(li)(v, LI_tab)
    if li_apart:
        LI = _materialize(LI, v[0] >= 0)
    LU = LUp                    # without windows log P(U|O) has no padding (`WindowLayout.pw`)
    score = LI + LU + LS
    return jax.vmap(lambda s, k, j: _select(s, lay.config, k, j))(score, keys, j)
