"""Cell-wise readings (`readings.CELLS`) and the window kernel's pieces for them
(`engine.kernels.cells`): each cell form is its reading voxel for voxel, its maps are monotone
in d² so that a tile's hull holds them, the sup of log P(U|O) over an interval bounds the
density there, and under tiny windows and on a 3-D grid the window kernel's trials stay the
dense reference's."""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import reference as R
from hypothesis import given, settings
from hypothesis import strategies as st
from test_window import _run, _same

from hapjax.engine import kernels as ex
from hapjax.engine.kernels import cells
from hapjax.model import readings as rd
from hapjax.model.config import ExploreConfig
from hapjax.model.materials import default_table
from hapjax.model.params import ExploreParams
from hapjax.model.scenarios import make_scenario

PARAMS = ExploreParams(u_sigma=1.7).as_arrays()


@pytest.mark.parametrize("shape", [(6, 5, 1), (5, 4, 3)])
@pytest.mark.parametrize("name", sorted(rd.CELLS))
def test_cells_are_their_readings(name, shape):
    """Ω and U of the cell form, fed each voxel's nearest visited voxel and d², are the reading's
    maps bit for bit (visited voxels included: d² = 0)."""
    cell, reading = rd.CELLS[name], rd.get_reading(name)

    @jax.jit            # one compile for the three seeds (eager, decay-omega took 4 s a shape)
    def both(x):
        c = rd.CellInputs(post=x.post_nearest, omega=x.omega[x.nearest], U=x.U[x.nearest], d2=x.d2_nearest)
        om = x.omega[x.nearest] if cell.omega is None else cell.omega(c, PARAMS, x.task)
        return (cell.U(c, PARAMS), om), rd.as_maps(reading(x, PARAMS))

    for seed in range(3):
        x = rd.example_inputs(shape, seed=seed, n_visits=4)
        (u, om), maps = both(x)
        np.testing.assert_array_equal(np.asarray(u), np.asarray(maps.U))
        np.testing.assert_array_equal(np.asarray(om), np.asarray(maps.omega))
        if cell.u_reach is not None:    # the promise the window kernel's map of log P(U|O) rests on
            assert cell.omega is None
            d2, Un = np.asarray(x.d2_nearest), np.asarray(x.U)[np.asarray(x.nearest)]
            assert np.any((d2 > 0) & (d2 <= cell.u_reach)) and np.any(d2 > cell.u_reach), "a weak example"
            np.testing.assert_array_equal(np.asarray(u), np.where(d2 <= cell.u_reach, Un, np.float32(1.0)))


@pytest.mark.parametrize("u_reach,two_d,n", [(0, True, 0), (1, True, 4), (1, False, 6), (2, True, 8),
                                             (2, False, 18), (4, True, 12)])
def test_reach_offsets(u_reach, two_d, n):
    """The offsets a touch writes under a cell with `u_reach`: every one with 0 < d² ≤ u_reach,
    none twice, z = 0 on a one-voxel-thick grid."""
    from hapjax.engine.kernels.levels import reach_offsets

    o = reach_offsets(u_reach, two_d)
    d2 = np.sum(o**2, axis=1)
    assert o.shape == (n, 3) and np.all((d2 > 0) & (d2 <= u_reach))
    assert len({tuple(r) for r in o}) == n and (not two_d or not o[:, 2].any())


def test_the_face_and_decay_readings_keep_u_as_a_map():
    """`nearest-face` (reach 1) and `nearest-decay` (u_far) run on the window kernel's map of
    log P(U|O), as `nearest` does: no cell-wise evaluation, nothing kept per visit but the
    log-likelihoods; under `decay-omega` (u_far too) Ω varies over the cell by d²."""
    from hapjax.engine.kernels.levels import reach_offsets, window_layout

    face = window_layout((30, 60, 1), ExploreConfig(reading="nearest-face"), 64)
    assert face.cell is None and face.nearest and face.u_reach == 1 and face.u_cell is None
    assert len(reach_offsets(face.u_reach, face.two_d)) == 4
    decay = window_layout((30, 60, 1), ExploreConfig(reading="nearest-decay"), 64)
    assert decay.cell is None and decay.u_cell is rd.CELLS["nearest-decay"] and decay.u_reach == 0
    assert decay.u_row == 128 and decay.d2_vals[decay.u_row - 1] == 346    # σ ≤ 2.48 within the row
    omega = window_layout((30, 60, 1), ExploreConfig(reading="decay-omega"), 64)
    assert omega.cell is None and omega.u_cell is omega.omega_cell is rd.CELLS["decay-omega"]
    assert decay.omega_cell is None and face.omega_cell is None


@settings(max_examples=40, deadline=None)
@given(sigma=st.floats(0.05, 12.0), seed=st.integers(0, 2**16), n=st.sampled_from([2, 10, 64]),
       peak=st.booleans())
def test_u_far_is_the_value_at_infinity(sigma, seed, n, peak):
    """The promise `Cell.u_far` makes (the window kernel's map of log P(U|O) under
    `nearest-decay` rests on it): U at every d² ≥ u_far(params) is U at d² = ∞, bit for bit —
    for owners near certain (p = 1 in float32) and not, and for 2–64 materials."""
    rng = np.random.default_rng(seed)
    raw = rng.normal(size=n) * (60.0 if peak else 2.0)
    post = np.exp(raw - raw.max())
    post = jnp.asarray(post / post.sum(), jnp.float32)
    p = ExploreParams(u_sigma=sigma).as_arrays()
    for name, cell in rd.CELLS.items():
        if cell.u_far is not None:
            far, u, other, om, om_other = (np.asarray(a) for a in _u_beyond_far(cell, p, post))
            np.testing.assert_array_equal(u[:-1], np.full(len(u) - 1, u[-1]), err_msg=f"{name}, u_far {far}")
            # and the value at ∞ is every owner's (umap.window_cells leaves far voxels as they are)
            np.testing.assert_array_equal(other, u[-1], err_msg=f"{name}: U at ∞ depends on the owner")
            # Ω too, where it varies over the cell (the window kernel writes decay-omega's Ω near
            # the touch only)
            np.testing.assert_array_equal(om[:-1], np.full(len(om) - 1, om[-1]), err_msg=f"{name} Ω, u_far {far}")
            np.testing.assert_array_equal(om_other, om[-1], err_msg=f"{name}: Ω at ∞ depends on the owner")


#: d² at and beyond u_far where the promise is checked: u_far rounded up plus 0 … 49, then
#: 1.01, 1.5, 2 and 10 times that, the paper's grid's largest d² (or u_far, if larger) and 10⁶
_FAR_STEPS = np.arange(50.0)


@partial(jax.jit, static_argnums=0)
def _u_beyond_far(cell, p, post):
    """(u_far, U at the d² of _FAR_STEPS beyond it and at ∞, U at ∞ of another owner: certain of
    the last material, Ω 0.1, U 0.9; and Ω likewise, where the cell sets it, else zeros), one
    compile per cell and N."""
    far = cell.u_far(p)
    top = jnp.ceil(far)
    d2 = jnp.concatenate([top + _FAR_STEPS, top * jnp.asarray([1.01, 1.5, 2.0, 10.0]),
                          jnp.stack([jnp.maximum(4322.0, far), jnp.float32(1e6), jnp.float32(jnp.inf)])])
    other = cells.at_v(jnp.zeros_like(post).at[-1].set(1.0), jnp.float32(0.1), jnp.float32(0.9),
                       jnp.full((1,), jnp.inf, jnp.float32))
    mine = cells.at_v(post, jnp.float32(0.5), jnp.float32(0.5), d2.astype(jnp.float32))
    task = jnp.asarray([0, post.shape[0] - 1], jnp.int32)
    om = (cell.omega(mine, p, task), cell.omega(other, p, task)[0]) if cell.omega is not None else (jnp.zeros_like(d2), 0.0)
    return far, cell.U(mine, p), cell.U(other, p)[0], *om


@jax.jit
def _cell_profiles(post, Ov, Uv, sigma):
    """Every built-in cell map of one owner at d² = 0 … 400, and each one's hull from every d₀."""
    p = ExploreParams(u_sigma=sigma).as_arrays()
    d2 = jnp.arange(401, dtype=jnp.float32)
    task = jnp.asarray([7, 9], jnp.int32)
    out = {}
    for name, cell in rd.CELLS.items():
        fns = {"U": lambda c, cell=cell: cell.U(c, p)}
        if cell.omega is not None:
            fns["omega"] = lambda c, cell=cell: cell.omega(c, p, task)
        for what, fn in fns.items():
            out[name, what] = (fn(cells.at_v(post, Ov, Uv, d2)), cells.hull(fn, d2, post, Ov, Uv))
    return out


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10**6), spread=st.floats(0.1, 12.0), sigma=st.floats(0.2, 6.0))
def test_a_cells_maps_lie_in_its_hull(seed, spread, sigma):
    """`readings.Cell`'s promise, which the tile bounds rest on: every value at d² ≥ d₀ lies in
    the hull of the values at d₀ and at ∞ (posteriors from flat to near-certain)."""
    rng = np.random.default_rng(seed)
    raw = rng.normal(size=10) * spread
    lp = raw - np.logaddexp.reduce(raw)
    post = jnp.asarray(np.exp(lp), jnp.float32)
    Ov, Uv = float(R.omega(np.exp(lp), 7, 9)), float(R.uncertainty(np.exp(lp)))
    for (name, what), (vals, (lo, hi)) in _cell_profiles(post, jnp.float32(Ov), jnp.float32(Uv), sigma).items():
        # scored as clipped to [0, 1] (`target.log_beta`): an entropy can round to 1 + 1 ulp
        vals, lo, hi = np.clip(np.asarray(vals), 0.0, 1.0), np.asarray(lo), np.asarray(hi)
        # suffix extremes: the range of the map over d² ≥ d₀
        smin = np.minimum.accumulate(vals[::-1])[::-1]
        smax = np.maximum.accumulate(vals[::-1])[::-1]
        assert np.all(lo <= smin) and np.all(hi >= smax), (name, what)


_sup_on = jax.jit(cells.log_beta_sup_on)     # one compile for every example


@settings(max_examples=40, deadline=None)
@given(a=st.floats(0.3, 8.0), b=st.floats(0.3, 8.0), lo=st.floats(0.0, 1.0), w=st.floats(0.0, 1.0))
def test_log_beta_sup_on_bounds_the_density_on_an_interval(a, b, lo, w):
    """log_beta_sup_on(lo, hi) ≥ the clipped log density anywhere in [lo, hi] (SciPy, fine grid),
    and is one of its values there (an end or x*)."""
    lo = float(np.float32(lo))
    hi = float(np.float32(lo + w * (1.0 - lo)))     # the interval as float32 holds it
    nrm = float(jax.scipy.special.betaln(a, b))
    sup = float(_sup_on(jnp.float32(lo), jnp.float32(hi), jnp.float32(a), jnp.float32(b), jnp.float32(nrm)))
    xs = np.concatenate([np.linspace(lo, hi, 20001), [lo, hi]])
    ref = float(np.max(R.log_beta(xs, a, b)))
    assert sup >= ref - 1e-4 * max(1.0, abs(ref))
    xstar = np.clip((a - 1) / (a + b - 2) if a + b != 2 else 0.0, lo, hi)
    assert sup <= float(np.max(R.log_beta(np.array([lo, hi, xstar]), a, b))) + 1e-4 * max(1.0, abs(ref))


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(rd.CELLS))
def test_tiny_windows_on_a_3d_grid(name):
    """A 9×11×5 grid under windows of half-width 1 and 2: most touches go on to the wider window
    and the full grid, where U is evaluated over the whole grid; per-trial parameters off the
    defaults (b_U ≥ 1: test_readings' OFF_DEFAULTS says why). The trials are the dense reference's."""
    table = default_table()
    x, y, z = np.meshgrid(np.arange(9), np.arange(11), np.arange(5), indexing="ij")
    sc = make_scenario(np.where(x + 0.5 * y + 0.8 * z < 8.5, 7, 9), (4, 1, 2), (7, 9), name="c3d")
    n, H = 8, 30
    cfg = ExploreConfig(reading=name, horizon=H)
    keys = ex.trial_keys(13, np.arange(n))
    f32 = partial(jnp.asarray, dtype=jnp.float32)
    params = ex.broadcast_params(ExploreParams(max_touches=H), n)
    params = params.replace(beta_U_a=f32(np.linspace(0.6, 6.0, n)), beta_U_b=f32(np.linspace(1.0, 3.0, n)),
                                 u_sigma=f32(np.linspace(0.4, 4.0, n)))
    w = _run(table, sc, keys, cfg, "fast", radii=(1, 2), params=params)
    _same(w, _run(table, sc, keys, cfg, "dense", params=params), f"3-D/{name}")
    passed = np.asarray(w.n_full).sum(axis=0)
    if rd.CELLS[name].proof:
        assert passed[0] > 0 and passed[1] > 0, passed      # both wider levels are exercised
    else:   # no windows (`Cell.proof`): every touch but a trial's last is searched over the grid
        assert passed.shape == (1,) and passed[0] == int(np.asarray(w.l).sum()) - n, passed
