"""The windowed kernel (`explore.trials_window`, kernel 'fast'): its proof's pieces against
references, and its trials equal to the incremental kernel's touch for touch — also when tiny
windows send most touches through the wider levels and the full-grid argmax.

Scenarios share one name (a static field of Scenario) so that runs of one shape and config
share one compiled kernel, as in test_explore.
"""

from __future__ import annotations

import dataclasses
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import reference as R
from hypothesis import given, settings
from hypothesis import strategies as st
from jax.scipy.special import betaln

from hapjax.engine import cache as executables
from hapjax.engine import kernels as ex
from hapjax.engine.kernels.levels import window_layout
from hapjax.model import target as tar
from hapjax.model.config import ExploreConfig
from hapjax.model.materials import default_table
from hapjax.model.params import ExploreParams
from hapjax.model.scenarios import builtin_scenarios, make_scenario

H = 40
B = 4       # trials per batch: with H, the batch shape of test_explore's runs (one compiled fast kernel)
B3D = 8     # trials on the 3-D grid


@pytest.fixture(scope="module")
def table():
    return default_table()


@pytest.fixture(scope="module")
def scenarios(table):
    # unnamed, as `simulate` passes them: a batch of test_explore's shape and config is one kernel
    return {n: dataclasses.replace(sc, name="") for n, sc in builtin_scenarios(table).items()}


def _run(table, sc, keys, config, kernel, radii=None, params=None):
    """Traces of a batch (default parameters unless given: one compile per config either way).
    Without `radii`, through hapjax's executable cache (`hapjax.engine.cache.run_batch`, what
    `simulate` calls), so that a batch of test_explore's shape and config loads its kernel."""
    if params is None:
        params = ex.broadcast_params(ExploreParams(max_touches=H), keys.shape[0])
    if radii is None:
        return executables.run_batch(table, sc, params, keys, config, True, kernel)
    return _window_jit(table, sc, params, keys, config, radii)


@partial(jax.jit, static_argnames=("config", "radii"))
def _window_jit(table, sc, params, keys, config, radii):
    return ex.trials_window(table, sc, params, keys, config, True, radii=radii)


def _same(a, b, what):
    act = np.asarray(b.active, bool)
    np.testing.assert_array_equal(np.asarray(a.active, bool), act, err_msg=what)
    np.testing.assert_array_equal(np.where(act, np.asarray(a.path), -1), np.where(act, np.asarray(b.path), -1),
                                  err_msg=what)
    for f in ("l", "gamma", "covered", "e", "c"):
        np.testing.assert_array_equal(np.asarray(getattr(a, f)), np.asarray(getattr(b, f)), err_msg=f"{what}: {f}")


# under -m slow: the default run keeps the window kernel against the incremental one where the
# paper's scenarios do not reach (a 3-D grid, tiny windows), and against the dense kernel on the
# paper's scenarios (test_explore)
@pytest.mark.slow
@pytest.mark.parametrize("fill,tie", [("nearest", "first"), ("prior", "random"), ("nearest", "random"),
                                      ("prior", "first")])
def test_window_equals_incremental(table, scenarios, fill, tie):
    """Every scenario: the windowed kernel's traces are the incremental kernel's, touch for touch."""
    cfg = ExploreConfig(fill=fill, tie=tie, horizon=H)
    keys = ex.trial_keys(3, np.arange(B))
    for name, sc in scenarios.items():
        w = _run(table, sc, keys, cfg, "fast")
        _same(w, _run(table, sc, keys, cfg, "incremental"), f"{name}/{fill}/{tie}")
        assert w.n_full.shape == (B, 2)


# under -m slow: the default run has the tiny windows on a 3-D grid (below)
@pytest.mark.slow
@pytest.mark.parametrize("fill", ["nearest", "prior"])
def test_tiny_windows_go_through_every_level(table, scenarios, fill):
    """Windows of half-width 1 and 2 prove few touches: most go on to the second window and to
    the full grid, through both the gathered slots and the whole-batch branch. The trials stay
    those of the incremental kernel."""
    cfg = ExploreConfig(fill=fill, horizon=H)
    keys = ex.trial_keys(5, np.arange(B))
    sc = scenarios["III"]
    w = _run(table, sc, keys, cfg, "fast", radii=(1, 2))
    _same(w, _run(table, sc, keys, cfg, "incremental"), f"III/{fill} radii (1, 2)")
    passed = np.asarray(w.n_full).sum(axis=0)
    touches = int(np.sum(w.l))
    assert passed[0] > touches // 8, (passed, touches)     # the first window often not proved
    assert passed[1] > 0, passed                            # some reach the full grid


def test_fast_kernel_proves_most_touches(table, scenarios):
    """On the paper's scenarios with 'nearest' the first window settles ≥ 90 % of the touches."""
    cfg = ExploreConfig(horizon=H)
    keys = ex.trial_keys(0, np.arange(B))
    for name, sc in scenarios.items():
        w = _run(table, sc, keys, cfg, "fast")
        frac = float(np.sum(np.asarray(w.n_full)[:, 0])) / float(np.sum(w.l))
        assert frac < 0.1, (name, frac)


@settings(max_examples=40, deadline=None)
@given(a=st.floats(0.2, 6.0), b=st.floats(0.2, 6.0), s=st.floats(0.0, 1.0))
def test_log_beta_sup_bounds_the_clipped_density(a, b, s):
    """log_beta_sup(s) ≥ max of log_beta over x ∈ [0, s] (SciPy, fine grid incl. the ends), and
    is attained: it is no more than the grid's max plus the grid's resolution error. The
    reference reads s as float32 holds it (s = 0.99999 at b = 0.5 is 0.0007 apart otherwise)."""
    s = float(np.float32(s))
    sup = float(ex.log_beta_sup(jnp.float32(s), jnp.float32(a), jnp.float32(b)))
    xs = np.concatenate([np.linspace(0.0, s, 20001), [s]])
    ref = float(np.max(R.log_beta(xs, a, b)))
    assert sup >= ref - 1e-4 * max(1.0, abs(ref))
    # the sup is a value of the density at a point of [0, s] (an end or x*): not above its max
    xstar = np.clip((a - 1) / (a + b - 2) if a + b != 2 else 0.0, 0.0, s)
    exact = float(np.max(R.log_beta(np.array([0.0, s, xstar]), a, b)))
    assert sup == pytest.approx(max(exact, ref), rel=1e-4, abs=1e-4)


def test_tile_shape():
    assert ex._tile_shape((30, 60, 1)) == (5, 10, 1)
    for shape in [(31, 7, 3), (64, 12, 10), (1, 1, 1)]:
        t = ex._tile_shape(shape)
        assert all(s % q == 0 and s // q <= 8 for s, q in zip(shape, t)), (shape, t)


def test_window_fits_guards_the_int32_key():
    assert ex.window_fits((30, 60, 1), 10000)
    assert not ex.window_fits((500, 500, 100), 10000)


def test_block_saliency_is_the_map_saliency():
    """saliency_of_padded of the edge-padded map (as the window cuts it) is target.saliency, bit for bit."""
    rng = np.random.default_rng(0)
    for shape in [(9, 11, 1), (6, 7, 5)]:
        om = jnp.asarray(np.round(rng.random(shape) * 2**20) / 2**20, jnp.float32)
        full = np.asarray(tar.saliency(om))
        padded = jnp.pad(om, 1, mode="edge")
        blk = np.asarray(tar.saliency_of_padded(padded[:, :, 1], 2)[:, :, None] if shape[2] == 1
                         else tar.saliency_of_padded(padded, 3))
        np.testing.assert_array_equal(blk, full)


def _grid_3d():
    x, y, z = np.meshgrid(np.arange(9), np.arange(11), np.arange(5), indexing="ij")
    m = np.where(x + 0.5 * y + 0.8 * z < 8.5, 7, 9)          # silicone | wood, a slanted plane
    return make_scenario(m, (4, 1, 2), (7, 9), name="w3d")


# under -m slow: the default run has the tiny windows on this grid (below)
@pytest.mark.slow
@pytest.mark.parametrize("fill", ["nearest", "prior"])
def test_window_on_a_3d_grid(table, fill):
    """A 9×11×5 grid (a 3-D block per window, the z halo, tiles along z): the windowed kernel's
    trials are the dense kernel's; the first window does not cover the grid,
    so the proof and the wider level are exercised. (This test found log P(I|O) = NaN at the
    largest distance of this grid under vmap: ‖v − ô‖/d_max rounded to 1 + 1 ulp; `inhibition`
    now clips d to [0, 1].)"""
    sc = _grid_3d()
    cfg = ExploreConfig(fill=fill, horizon=30)
    keys = ex.trial_keys(11, np.arange(B3D))
    params = ex.broadcast_params(ExploreParams(max_touches=30), B3D)
    w = _run(table, sc, keys, cfg, "fast", params=params)
    _same(w, _run(table, sc, keys, cfg, "dense", params=params), f"3-D/{fill}")
    assert np.all(np.asarray(w.path)[np.asarray(w.active, bool)] < sc.materials.size)


def test_tiny_windows_on_a_3d_grid_go_through_every_level(table):
    """The two tests above in one (one compile of each kernel): windows of half-width 1 and 2 on
    the 3-D grid (3-D blocks, the z halo, tiles along z) prove few touches, so most go on to the
    second window and to the full grid. The trials are the dense kernel's."""
    sc = _grid_3d()
    cfg = ExploreConfig(horizon=30)
    keys = ex.trial_keys(11, np.arange(B3D))
    params = ex.broadcast_params(ExploreParams(max_touches=30), B3D)
    w = _run(table, sc, keys, cfg, "fast", radii=(1, 2), params=params)
    _same(w, _run(table, sc, keys, cfg, "dense", params=params), "3-D radii (1, 2)")
    passed = np.asarray(w.n_full).sum(axis=0)
    touches = int(np.sum(w.l))
    assert passed[0] > touches // 8, (passed, touches)     # the first window often not proved
    assert passed[1] > 0, passed                            # some reach the full grid
    assert np.all(np.asarray(w.path)[np.asarray(w.active, bool)] < sc.materials.size)


def test_window_with_a_general_beta_S(table, scenarios):
    """P(S|O,T) with b ≠ 1 for some trials of the batch (the general log-density, not the b = 1
    shortcut) and per-trial inhibition and Beta parameters: still the incremental kernel's trials."""
    cfg = ExploreConfig(horizon=H)
    keys = ex.trial_keys(2, np.arange(B))
    params = ex.broadcast_params(ExploreParams(max_touches=H), B)
    f32 = partial(jnp.asarray, dtype=jnp.float32)      # strong float32, as broadcast_params': one compile
    params = params.replace(beta_S_b=f32(np.where(np.arange(B) % 2 == 0, 1.0, 1.5)),
                            beta_S_a=f32(np.linspace(2.0, 4.0, B)), beta=f32(np.linspace(6.0, 12.0, B)))
    sc = scenarios["II"]
    w = _run(table, sc, keys, cfg, "fast", params=params)
    _same(w, _run(table, sc, keys, cfg, "incremental", params=params), "II, mixed P(S|O,T)")


# by default the cell-wise case; random ties on the window kernel are test_explore's
# (test_fast_equals_dense_random_ties_noise), so their case with slots runs under -m slow
@pytest.mark.parametrize("reading,tie", [pytest.param("nearest", "random", marks=pytest.mark.slow),
                                         ("nearest-decay", "first")])
def test_slots_refilled_out_of_step_give_the_dense_trials(table, scenarios, reading, tie):
    """12 trials through 9 slots (`window.trials_window`'s pool), each with parameters of its own
    and a stop rule that ends it at a touch of its own (a horizon of 37, not a multiple of the
    block): a slot takes the next trial's tables, key and touch index, so every trial is the one
    the dense kernel runs on its own, touch for touch (random ties read the touch index). Nine
    slots are more than `levels.SMALL_BATCH`: the wider levels refine K at a time as well."""
    n, h = 12, 37
    cfg = ExploreConfig(reading, tie=tie, horizon=h)
    keys = ex.trial_keys(5, np.arange(n))
    f32 = partial(jnp.asarray, dtype=jnp.float32)
    params = ex.broadcast_params(ExploreParams(max_touches=h), n).replace(
        stop_coverage=f32(np.linspace(0.3, 0.95, n)), beta_U_a=f32(np.linspace(3.0, 5.0, n)),
        beta=f32(np.linspace(6.0, 12.0, n)), u_sigma=f32(np.linspace(0.8, 2.0, n)))
    sc = scenarios["I"]
    assert window_layout(sc.shape, cfg, 9).slots[0] < 9                     # the K-at-a-time copy
    w = executables.run_batch(table, sc, params, keys, cfg, True, "fast", None, 9)
    l = np.asarray(w.l)
    assert len(set(l.tolist())) > 2 and l.min() < h        # the slots refill out of step
    _same(w, executables.run_batch(table, sc, params, keys, cfg, True, "dense"), f"{reading}, 9 slots")


def test_flat_saliency_is_the_padded_saliency():
    """saliency_of_flat on a flattened haloed block is saliency_of_padded's interior, bit for bit
    (a batch of blocks, 2-D and 3-D)."""
    rng = np.random.default_rng(1)
    for blk in [(7, 9), (5, 6, 7)]:
        om = jnp.asarray(np.round(rng.random((4,) + blk) * 2**20) / 2**20, jnp.float32)
        ref = np.asarray(jax.vmap(lambda q, blk=blk: tar.saliency_of_padded(q, len(blk)))(om))
        st = tuple(int(np.prod(blk[i + 1:])) for i in range(len(blk)))
        flat = np.asarray(tar.saliency_of_flat(om.reshape(4, -1), st))
        k = np.arange(flat.shape[1]) + sum(st)
        pos = np.stack(np.unravel_index(k, blk), -1)
        interior = np.all((pos >= 1) & (pos <= np.asarray(blk) - 2), axis=-1)
        got = flat[:, interior]
        np.testing.assert_array_equal(got, ref.reshape(4, -1))


@settings(max_examples=30, deadline=None)
@given(x=st.floats(0.0, 1.0), a=st.floats(0.3, 6.0))
def test_log_beta_b1_is_log_beta_at_b_1(x, a):
    xs = jnp.asarray([x, 0.0, 1.0, 0.5, 1e-7], jnp.float32)
    np.testing.assert_array_equal(np.asarray(tar.log_beta_b1(xs, jnp.float32(a), jnp.float32(1.0))),
                                  np.asarray(tar.log_beta(xs, jnp.float32(a), jnp.float32(1.0))))


@settings(max_examples=30, deadline=None)
@given(x=st.floats(0.0, 1.0), a=st.floats(0.3, 6.0), b=st.floats(0.3, 6.0))
def test_log_beta_with_its_normaliser_passed_in_is_the_same_bits(x, a, b):
    """The windowed kernel computes betaln once per trial (in one stacked call) and passes it to
    log_beta / log_beta_b1: the same bits as computing it inside, eager and under jit."""
    xs = jnp.asarray([x, 0.0, 1.0, 0.5, 1e-7], jnp.float32)
    a_, b_ = jnp.float32(a), jnp.float32(b)
    n = betaln(jnp.stack([a_, a_, jnp.float32(2.5)]), jnp.stack([b_, jnp.float32(1.0), b_]))
    for fn, bb, nn in ((tar.log_beta, b_, n[0]), (tar.log_beta_b1, jnp.float32(1.0), n[1])):
        np.testing.assert_array_equal(np.asarray(fn(xs, a_, bb, nn)), np.asarray(fn(xs, a_, bb)))
        np.testing.assert_array_equal(np.asarray(jax.jit(fn)(xs, a_, bb, nn)),
                                      np.asarray(jax.jit(fn)(xs, a_, bb)))


def test_touch_normals_are_jax_random_normal_of_the_folded_key():
    """touch_normals uses hapjax's unrolled threefry: bit for bit jax.random's stream, so a trial
    is the same as drawn with jax.random.normal(fold_in(key, j), (2,)) (which it used to call)."""
    keys = ex.trial_keys(7, np.arange(32), 3)
    js = jnp.asarray([0, 1, 2, 7, 99, 103, 12345, 2**31 - 1, 2**32 - 1], jnp.uint32)
    draw = lambda f: jax.vmap(lambda j: jax.vmap(lambda k: f(k, j))(keys))(js)  # noqa: E731
    want = draw(lambda k, j: jax.random.normal(jax.random.fold_in(k, j), (2,), jnp.float32))
    np.testing.assert_array_equal(np.asarray(jax.jit(lambda: draw(ex.touch_normals))()), np.asarray(want))
    np.testing.assert_array_equal(np.asarray(ex.touch_normals(jax.random.key_data(keys[3]), 7)),
                                  np.asarray(want[3, 3]))   # js[3] = 7, raw key data


def test_block_normals_are_the_per_touch_draws():
    """The windowed kernel draws a scan block's normals at once; they are touch_normals(key, j)."""
    keys = ex.trial_keys(4, np.arange(3))
    js = jnp.arange(ex.BLOCK) + 16
    batched = jax.vmap(lambda j: jax.vmap(lambda k: ex.touch_normals(k, j))(keys))(js)
    one = jax.jit(ex.touch_normals)          # one compile for every (key, j), not one per eager op
    for i in range(3):
        for t, j in enumerate(np.asarray(js)):
            np.testing.assert_array_equal(np.asarray(batched[t, i]), np.asarray(one(keys[i], int(j))))


def test_inhibition_is_finite_at_and_beyond_the_largest_distance():
    """d = ‖v − ô‖/d_max may round to 1 + 1 ulp; I must stay in [0, 1], not NaN (it was NaN on a
    9×11×5 grid under vmap, which sent the incremental kernel to voxel V)."""
    d = jnp.asarray([1.0, np.nextafter(np.float32(1), np.float32(2)), 0.0], jnp.float32)
    i = np.asarray(tar.inhibition(d, jnp.float32(1.01), jnp.float32(9.0)))
    assert np.all(np.isfinite(i)) and np.all((i >= 0) & (i <= 1)), i
    for shape in [(9, 11, 5), (30, 60, 1), (31, 7, 3)]:
        t = jax.jit(jax.vmap(lambda q, shape=shape: ex.log_inhibition_table(q, shape)))(
            ex.broadcast_params(ExploreParams(), 3))
        assert np.all(np.isfinite(np.asarray(t))), shape


#: Ŝ is a difference of Ω values on Ω's grid of 2^-20 (`target.omega`), so it is 0 or ≥ 2^-20,
#: never a float32 subnormal — which XLA:CPU flushes to zero (`s > 0` is false for 1e-45).
_NOT_SUBNORMAL = st.floats(0.0, 1.0).filter(lambda s: s == 0.0 or s >= float(np.finfo(np.float32).tiny))


@settings(max_examples=60, deadline=None)
@given(s=_NOT_SUBNORMAL, a=st.floats(0.2, 6.0), b=st.floats(0.2, 6.0))
def test_sup_table_bounds_the_sup(s, a, b):
    """The fast kernel's tile bound reads sup log P(S|O,T) on [0, Ŝ] from a table at bin
    `sup_bin(Ŝ)`: that grid point is ≥ Ŝ (0 only for Ŝ = 0), so the value bounds the exact sup
    (to float rounding near x*, which the proof's PROOF_MARGIN covers)."""
    s32 = jnp.float32(s)
    k = int(ex.sup_bin(s32))
    assert 0 <= k <= ex.S_BINS and k / ex.S_BINS >= float(s32) and (k == 0) == (float(s32) == 0.0)
    grid = jnp.arange(ex.S_BINS + 1, dtype=jnp.float32) / ex.S_BINS
    table = ex.log_beta_sup(grid, jnp.float32(a), jnp.float32(b))
    sup = float(ex.log_beta_sup(s32, jnp.float32(a), jnp.float32(b)))
    assert float(table[k]) >= sup - 1e-5 * max(1.0, abs(sup))


@pytest.mark.parametrize("halo", [False, True])
def test_widened_tile_bounds_hold_the_fill(halo):
    """`widen_tile_bounds` (the fast kernel's bounds on max/min of the `nearest` fill over each tile
    with its neighbour tiles, exact at each block's start and widened per touch) always brackets
    the exact max and min over each box, computed here in NumPy from a random walk with revisits
    on a 3-D grid, and is exact at the first touch. Plain tiles too (`halo=False`)."""
    shape, H = (10, 12, 2), 48
    lo, hi, T = ex.tile_boxes(shape, halo=halo)
    lo, hi = np.asarray(lo), np.asarray(hi)
    assert len(lo) == int(np.prod(T))
    if not halo:   # tiles partition the grid
        assert np.all(hi - lo + 1 == np.asarray(ex._tile_shape(shape)))

    def boxes(m, red):
        return np.array([red(m[a[0]:b[0] + 1, a[1]:b[1] + 1, a[2]:b[2] + 1]) for a, b in zip(lo, hi)])

    rng = np.random.default_rng(3)
    coords = np.stack(np.meshgrid(*(np.arange(s) for s in shape), indexing="ij"), -1)
    widen = jax.jit(ex.widen_tile_bounds, static_argnames="H")
    for walk in range(3):
        v = rng.integers(0, shape)
        own = np.full(shape, np.iinfo(np.int32).max, np.int64)
        fill = np.full(shape, 0.5, np.float32)
        tfirst = {}
        for j in range(H):
            if j % ex.BLOCK == 0:          # block start: exact
                tmax, tmin, tkey = boxes(fill, np.max), boxes(fill, np.min), boxes(own, np.max)
            if j and rng.random() < 0.3:   # a revisit of an earlier voxel
                v = np.asarray(list(tfirst)[rng.integers(len(tfirst))])
            else:
                v = np.clip(v + rng.integers(-2, 3, 3), 0, np.asarray(shape) - 1)
            tv = tfirst.setdefault(tuple(int(q) for q in v), j)
            om = np.float32(rng.random())
            new = np.sum((coords - v) ** 2, -1) * H + tv
            claim = new <= own
            own, fill = np.minimum(own, new), np.where(claim, om, fill)
            tmax, tmin = (np.asarray(q) for q in widen(
                jnp.asarray(tmax), jnp.asarray(tmin), jnp.asarray(np.minimum(tkey, 2**31 - 1), jnp.int32),
                jnp.asarray(lo), jnp.asarray(hi), jnp.asarray(v, jnp.int32), jnp.int32(tv), H,
                jnp.float32(om), j == 0))
            assert np.all(tmax >= boxes(fill, np.max)) and np.all(tmin <= boxes(fill, np.min)), (walk, j)
            if j == 0:
                assert np.all(tmax == om) and np.all(tmin == om)


@pytest.mark.parametrize("shape", [(10, 12, 1), (6, 8, 4)])
def test_raised_tile_max_saliency_bounds_the_map(shape):
    """`raise_tile_max_saliency` (the fast kernel's `prior` tile bounds on S, exact at a block's
    start) bounds the exact tile max of S (SciPy's Sobel, `reference.saliency`) after each of a
    run of single-voxel changes, edges and corners included, and is exact where S only rose."""
    tsh = ex._tile_shape(shape)
    T = tuple(s // t for s, t in zip(shape, tsh))

    def tile_max(S):
        return S.reshape(T[0], tsh[0], T[1], tsh[1], T[2], tsh[2]).max(axis=(1, 3, 5)).reshape(-1)

    rng = np.random.default_rng(5)
    raise_ = jax.jit(ex.raise_tile_max_saliency)
    om = np.full(shape, 0.5, np.float32)
    tmax = tile_max(R.saliency(om))
    corners = [np.zeros(3, int), np.asarray(shape) - 1]
    for k in range(40):
        v = corners[k] if k < 2 else rng.integers(0, shape)
        om[tuple(v)] = np.float32(rng.random())
        tmax = np.asarray(raise_(jnp.asarray(tmax), jnp.asarray(om), jnp.asarray(v, jnp.int32)))
        exact = tile_max(R.saliency(om))
        assert np.all(tmax >= exact - 1e-6), k
        if k == 0:      # from a flat map S only rose: the bound is exact
            np.testing.assert_allclose(tmax, exact, atol=1e-6)
