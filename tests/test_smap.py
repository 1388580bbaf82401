"""log P(S|O,T) kept as a map (`engine.kernels.smap`) for the readings searched over the whole grid
(`Cell.proof` False): a touch's update of the map equals the map recomputed over the grid, bit for
bit, whether its change stays in the window around the touch or reaches out of it."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hapjax.engine.kernels import smap
from hapjax.engine.kernels.levels import window_layout
from hapjax.errors import HapjaxError
from hapjax.model import readings as rd
from hapjax.model import target as tar
from hapjax.model.config import ExploreConfig
from hapjax.model.target import OMEGA_GRID

K = 24


def _fills(shape, seed):
    """K trials: a fill of Ω on its grid, a touched voxel v and the fill after the touch. The
    touch changed, in the first third of the trials, a box around v reaching at most
    S_WINDOW − 1 from it (the window's case); in the second third one voxel S_WINDOW from v
    along x or y, on the window's face, whose neighbour outside it sees the change; in the last
    third voxels anywhere."""
    rng = np.random.default_rng(seed)
    V, third = int(np.prod(shape)), K // 3
    old = rng.integers(0, OMEGA_GRID + 1, size=(K, V)) / OMEGA_GRID
    new = old.copy()
    lo = np.minimum(smap.S_WINDOW + 1, np.asarray(shape) - 1)
    hi = np.maximum(np.asarray(shape) - 2 - smap.S_WINDOW, lo)
    xyz = rng.integers(0, shape, size=(K, 3))
    xyz[third: 2 * third] = rng.integers(lo, hi + 1, size=(third, 3))    # windows clear of the faces
    v = np.ravel_multi_index(tuple(xyz.T), shape)
    coords = np.stack(np.unravel_index(np.arange(V), shape), -1)
    for k in range(K):
        if k < third:
            r = rng.integers(0, smap.S_WINDOW, size=3)
            box = np.all(np.abs(coords - xyz[k]) <= r, axis=1)
        elif k < 2 * third:
            c = xyz[k].copy()
            c[rng.integers(2)] += smap.S_WINDOW * rng.choice([-1, 1])
            box = np.all(coords == np.clip(c, 0, np.asarray(shape) - 1), axis=1)
        else:
            box = rng.random(V) < 0.05
        new[k, box] = rng.integers(0, OMEGA_GRID + 1, size=box.sum()) / OMEGA_GRID
    f32 = lambda a: jnp.asarray(a.reshape(K, shape[0], -1), jnp.float32)  # noqa: E731  the fill's layout
    return f32(old), f32(new), jnp.asarray(v, jnp.int32)


@pytest.mark.parametrize("shape", [(30, 60, 1), (7, 5, 1), (26, 7, 4)])
@pytest.mark.parametrize("b", [1.0, 1.5])
def test_refresh_gives_the_whole_grids_map(shape, b):
    """After `refresh`, log P(S|O,T) equals `grid_ls` of the new fill everywhere: on the paper's
    grid, on one narrower than the window (the window covers it) and on a 3-D grid that it covers
    along y and z only, with P(S|O,T)'s
    b = 1 shortcut and without. Changes that reach out of the window take the whole-grid path.
    The layout is `decay-omega`'s, at a touch not known to stay near (`near` False): `nearest-all`
    recomputes the whole map at every touch (`test_row_padded_fill_gives_the_same_map`)."""
    lay = window_layout(shape, ExploreConfig(reading="decay-omega"), K)
    assert lay.full and not lay.levels and not lay.fill_rows
    a = jnp.full((K,), 3.0, jnp.float32)
    q = (a, jnp.full((K,), b, jnp.float32), jax.scipy.special.betaln(a, jnp.full((K,), b, jnp.float32)))
    S_b1 = jnp.bool_(b == 1.0)
    old, new, v = _fills(shape, seed=len(shape) + int(10 * b))
    # everything an argument: XLA folds a computation on constants at compile time, with a log
    # of its own that can differ from the compiled one in the last bit
    @jax.jit
    def run(q, S_b1, v, old, new):
        got = smap.refresh(lay, q, S_b1, v, old, new, smap.grid_ls(lay, q, S_b1, old), jnp.bool_(False))
        return got, smap.grid_ls(lay, q, S_b1, new), smap.reaches_out(lay, v, old, new)

    got, want, far = (np.asarray(a) for a in run(q, S_b1, v, old, new))
    np.testing.assert_array_equal(got, want)
    assert not far[: K // 3].any()
    if min(shape[:2]) > 2 * smap.S_WINDOW + 2:     # the window and its halo do not cover the grid
        assert far[K // 3:].all()


@pytest.mark.parametrize("shape", [(30, 60, 1), (7, 5, 1), (1, 6, 1)])
def test_row_padded_fill_gives_the_same_map(shape):
    """`nearest-all` keeps its fill as `target.pad_rows` lays it out (`fill_rows`), and the fill's
    pass writes it from the mask laid out the same way: its whole-grid log P(S|O,T) equals that of
    the plain fill (`decay-omega`'s layout) in every bit, and a masked write of the padded fill is
    the padded masked write."""
    rows = window_layout(shape, ExploreConfig(reading="nearest-all"), K)
    plain = window_layout(shape, ExploreConfig(reading="decay-omega"), K)
    assert rows.fill_rows and not plain.fill_rows
    a = jnp.full((K,), 3.0, jnp.float32)
    b = jnp.full((K,), 1.5, jnp.float32)
    q = (a, b, jax.scipy.special.betaln(a, b))
    old, new, _ = _fills(shape, seed=5)
    Y = shape[1]
    pad = jax.vmap(lambda f: tar.pad_rows(f.reshape(-1), Y))
    mask = jnp.asarray(np.random.default_rng(6).random(old.shape) < 0.3)
    run = jax.jit(lambda q, o, n, m: (smap.grid_ls(rows, q, jnp.bool_(False), pad(n)),
                                      smap.grid_ls(plain, q, jnp.bool_(False), n),
                                      jnp.where(pad(m), 0.25, pad(o)), pad(jnp.where(m, 0.25, o))))
    got, want, written, padded = (np.asarray(x) for x in run(q, old, new, mask))
    np.testing.assert_array_equal(got, want)
    np.testing.assert_array_equal(written, padded)


def test_a_cell_searched_whole_keeps_its_u_as_a_map(monkeypatch):
    """A cell without a proof must keep log P(U|O) as a map: the layout says so rather than
    searching the grid with U evaluated voxel by voxel."""
    monkeypatch.setitem(rd.CELLS, "nearest-all", rd.Cell(U=lambda c, p: c.U, proof=False))
    with pytest.raises(HapjaxError, match="as a map"):
        window_layout((30, 60, 1), ExploreConfig(reading="nearest-all"), 8)
