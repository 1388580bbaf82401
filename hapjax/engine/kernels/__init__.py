"""The exploration trial: π_per and π_tar in an action–perception loop, scanned over touches.

Four kernels compute the same trial, touch for touch (the tests require it):
- `trials_window` ("fast", the engine): a batch of trials; per touch it updates what the touch
  changes and scores only a window around ô, proving by per-tile bounds that the window holds
  the global argmax (wider windows, then the full grid, for the few trials where it cannot).
- `trial` ("incremental"): updates only what a touch changes — the touched voxel's posterior,
  U and Ω, the nearest-visited fill by a strict-distance test against one precomputed offset
  table, coverage in the 3×3×3 window — reads I as a slice of a precomputed table of
  log P(I|O) over all offsets, and takes the argmax over the whole grid.
- `trials_minor` ("minor"): `trial`'s arithmetic with the batch on the minor axis.
- `trial_dense` ("dense", the reference): recomputes every map from the accumulated
  log-likelihoods and the path at every touch.

All are pure, scan blocks of touches with a done mask (`_run_steps`), and run a batch of trials
(keys by `fold_in(key, trial)`) and parameter settings (a leading axis of the params pytree).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
from jax.scipy.special import betaln

from hapjax.model import perception as per
from hapjax.engine.rng import fold_in_data, raw_key_data, trial_normals
from hapjax.model import target as tar
from hapjax.errors import HapjaxError
from hapjax.model.materials import MaterialTable
from hapjax.model.params import ExploreConfig, ExploreParams
from hapjax.model.scenarios import Scenario


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class TrialResult:
    """Per trial: l, Γ, Γ/l, covered; with trace, per touch: voxel, e, c and whether it happened.

    Shapes (one trial): scalars; trace arrays (horizon,). Batched: a leading trial axis.
    """

    l: jax.Array
    gamma: jax.Array
    gamma_per_l: jax.Array
    covered: jax.Array
    path: jax.Array | None = None      # flat voxel index of each touch
    e: jax.Array | None = None
    c: jax.Array | None = None
    active: jax.Array | None = None    # touch j happened (j < l)
    n_full: jax.Array | None = None    # windowed kernel: (levels,) touches past each window level


def flat_index(xyz, shape):
    return (xyz[..., 0] * shape[1] + xyz[..., 1]) * shape[2] + xyz[..., 2]


def unflatten(idx, shape):
    z = idx % shape[2]
    y = (idx // shape[2]) % shape[1]
    x = idx // (shape[1] * shape[2])
    return jnp.stack([x, y, z], axis=-1)


def offsets_sq(shape):
    """Squared distance of every offset (dx, dy, dz), dx ∈ [−(X−1), X−1] …: (2X−1, 2Y−1, 2Z−1)."""
    g = jnp.meshgrid(*(jnp.arange(-(s - 1), s, dtype=jnp.float32) for s in shape), indexing="ij")
    return g[0] ** 2 + g[1] ** 2 + g[2] ** 2


def _window_at(table, xyz, shape):
    """The (X, Y, Z) slice of an offset table centred on voxel xyz: entry v holds offset v − xyz."""
    X, Y, Z = shape
    return jax.lax.dynamic_slice(table, (X - 1 - xyz[0], Y - 1 - xyz[1], Z - 1 - xyz[2]), shape)


def max_sq_distance(shape) -> int:
    """The largest squared distance between voxel centres, ‖shape − 1‖²."""
    return sum((s - 1) ** 2 for s in shape)


def log_inhibition(params: ExploreParams, shape, d2, log_norm=None):
    """log P(I|O) at squared voxel distances d2 from ô, I from eq:inhibition_level_cell_v.

    Every kernel takes log P(I|O) from here (as tables), so all get the same bits. `log_norm`:
    betaln of P(I|O)'s parameters, if the caller has it (`target.log_beta`).
    """
    d = jnp.sqrt(jnp.asarray(d2, jnp.float32)) / tar.d_max(shape)
    return tar.log_beta(tar.inhibition(d, params.alpha, params.beta), params.beta_I_a, params.beta_I_b,
                        log_norm)


def log_inhibition_table(params: ExploreParams, shape):
    """log P(I|O) for every offset: (2X−1, 2Y−1, 2Z−1)."""
    return log_inhibition(params, shape, offsets_sq(shape))


def touch_normals(key, j):
    """The two standard normal draws of touch j of the trial with `key` (`perception.sense`'s):
    ``jax.random.normal(jax.random.fold_in(key, j), (2,))`` bit for bit (tested), by hapjax's
    unrolled threefry (`confusion.fold_in_data`, `confusion.trial_normals`). JAX lowers threefry
    on CPU to a rolled while loop: two of them per touch were 32 of the fast kernel's XLA
    kernels, each compiled apart, and ran slower than the fused unrolled hash."""
    return trial_normals(fold_in_data(raw_key_data(key), j)[None], 1)[0, :, 0]


def _touch_common(table, scenario, params, key, j, v, l, gamma, done, n_cov, covered, z=None):
    """Sense at v, update stop-rule bookkeeping. Returns (ec, ll, l, gamma, n_cov, covered, done, active).

    z: touch j's draws `touch_normals(key, j)` when drawn ahead (the windowed kernel draws a scan
    block's at once); drawn here otherwise. Either way the same bits.
    """
    shape = scenario.shape
    active = ~done
    m = scenario.materials.reshape(-1)[v]
    ec = per.sense_from(touch_normals(key, j) if z is None else z, table, m, params.noise)
    ll = per.log_likelihood(table, ec[0], ec[1])
    # coverage: benchmark voxels within Chebyshev distance 1 of v (3×3×3 window, padded grid)
    xyz = unflatten(v, shape)
    bench_p = jnp.pad(scenario.benchmark, 1)
    win_b = jax.lax.dynamic_slice(bench_p, xyz, (3, 3, 3))
    win_c = jax.lax.dynamic_slice(covered, xyz, (3, 3, 3))
    new = win_b & ~win_c
    n_cov = n_cov + jnp.where(active, jnp.sum(new, dtype=jnp.int32), 0)
    covered = jax.lax.dynamic_update_slice(covered, win_c | (win_b & active), xyz)
    l = l + active.astype(jnp.int32)
    gamma = gamma + jnp.where(active, scenario.dist_benchmark.reshape(-1)[v], 0.0)
    stop = n_cov.astype(jnp.float32) >= params.stop_coverage * scenario.n_benchmark.astype(jnp.float32)
    done = done | (active & (stop | (l >= params.max_touches)))
    return ec, ll, l, gamma, n_cov, covered, done, active


def _select(score, config, key, j):
    tie_key = jax.random.fold_in(jax.random.fold_in(key, j), 1) if config.tie == "random" else None
    return tar.select_target(score, tie_key)


def _finish(scenario, l, gamma, n_cov, ys, params, trace):
    covered = n_cov.astype(jnp.float32) >= params.stop_coverage * scenario.n_benchmark.astype(jnp.float32)
    lf = jnp.maximum(l, 1).astype(jnp.float32)
    res = TrialResult(l=l, gamma=gamma, gamma_per_l=gamma / lf, covered=covered)
    if trace:
        v, ec, active = ys
        # touches after the stop never happened: zero them, whatever a kernel computed there
        res = TrialResult(l=l, gamma=gamma, gamma_per_l=gamma / lf, covered=covered,
                          path=jnp.where(active, v, 0), e=jnp.where(active, ec[..., 0], 0.0),
                          c=jnp.where(active, ec[..., 1], 0.0), active=active)
    return res


def trial(table: MaterialTable, scenario: Scenario, params: ExploreParams, key: jax.Array,
          config: ExploreConfig = ExploreConfig(), trace: bool = False) -> TrialResult:
    """One exploration trial (SPEC "Exploration trial"), incremental kernel.

    Args:
      table: material model (traced).
      scenario: ground truth, start, task, benchmark (traced arrays, static shape).
      params: traced ExploreParams (scalars).
      key: this trial's key, fold_in(seed, trial).
      config: static readings (fill, tie rule, horizon).
      trace: keep the per-touch path and samples.

    Returns:
      TrialResult.
    """
    shape = scenario.shape
    V, N = scenario.materials.size, table.n
    a, b = scenario.task[0], scenario.task[1]
    LI_table = log_inhibition_table(params, shape)
    d2_table = offsets_sq(shape)
    LU_one = tar.log_beta(jnp.float32(1.0), params.beta_U_a, params.beta_U_b)
    nearest = config.fill == "nearest"

    init = dict(
        loglik=jnp.zeros((V, N), jnp.float32),
        LU=jnp.full((V,), LU_one, jnp.float32),          # log P(U|O) map, U = 1 unvisited
        omega_fill=jnp.full((V,), 0.5, jnp.float32),      # Ω as read by the saliency
        owner=jnp.full((V,), -1, jnp.int32),               # nearest visited voxel
        mindist=jnp.full((V,), jnp.inf, jnp.float32),      # its squared distance
        covered=jnp.zeros(tuple(s + 2 for s in shape), bool),
        n_cov=jnp.int32(0), l=jnp.int32(0), gamma=jnp.float32(0.0), done=jnp.bool_(False),
        target=flat_index(scenario.start, shape).astype(jnp.int32),
    )

    def step(s, j):
        v = s["target"]
        ec, ll, l, gamma, n_cov, covered, done, active = _touch_common(
            table, scenario, params, key, j, v, s["l"], s["gamma"], s["done"], s["n_cov"], s["covered"])
        row = s["loglik"][v] + ll
        lp = per.normalize(row)
        Uv, Ov = tar.uncertainty(lp), tar.omega(lp, a, b)
        loglik = s["loglik"].at[v].set(row)
        LU = s["LU"].at[v].set(tar.log_beta(Uv, params.beta_U_a, params.beta_U_b))
        xyz = unflatten(v, shape)
        if nearest:
            d2 = _window_at(d2_table, xyz, shape).reshape(-1)
            closer = d2 < s["mindist"]          # strict: equidistant keeps the earlier visit
            owner = jnp.where(closer, v, s["owner"])
            mindist = jnp.where(closer, d2, s["mindist"])
            omega_fill = jnp.where(owner == v, Ov, s["omega_fill"])
        else:
            owner, mindist = s["owner"], s["mindist"]
            omega_fill = s["omega_fill"].at[v].set(Ov)
        S = tar.saliency(omega_fill.reshape(shape)).reshape(-1)
        LI = _window_at(LI_table, xyz, shape).reshape(-1)
        score = LI + LU + tar.log_beta(S, params.beta_S_a, params.beta_S_b)
        nxt = _select(score, config, key, j)
        ns = dict(loglik=loglik, LU=LU, omega_fill=omega_fill, owner=owner, mindist=mindist,
                  covered=covered, n_cov=n_cov, l=l, gamma=gamma, done=done, target=nxt)
        return ns, ((v, ec, active) if trace else None)

    return _finish(scenario, *_run_steps(step, init, config.horizon, trace), params, trace)


#: Touches per scan block of the fast kernel; the batch stops after the block in which its
#: last trial stopped (the remaining steps of a `lax.scan` over the full horizon would all be
#: masked no-ops, so the result is the same as one scan of `horizon` steps).
BLOCK = 8


def _run_steps(step, init, horizon, trace, return_state=False, block_inputs=None, block_start=None):
    """Run `step` for `horizon` touches in scan blocks of BLOCK, leaving early once done.

    `step(state, j)` gets the touch index j, or `(j, x_j)` with `block_inputs`: a function of a
    block's touch indices (BLOCK,) returning per-touch inputs with a leading (BLOCK,) axis,
    computed once per block. `block_start(state)`, if given, updates the state before each block.

    Returns (l, gamma, n_cov, ys) with ys the per-touch outputs truncated to `horizon` (and the
    final state with `return_state`).
    """
    n_blocks = -(-horizon // BLOCK)
    if trace:
        def first_step():
            j0 = jnp.int32(0)
            x0 = j0 if block_inputs is None else (
                j0, jax.tree_util.tree_map(lambda q: q[0], block_inputs(jnp.arange(BLOCK))))
            return step(init, x0)[1]

        y0 = jax.eval_shape(first_step)
        bufs = jax.tree_util.tree_map(lambda a: jnp.zeros((n_blocks * BLOCK,) + a.shape, a.dtype), y0)
    else:
        bufs = None

    def body(carry):
        s, b, bufs = carry
        js = b * BLOCK + jnp.arange(BLOCK)
        if block_start is not None:
            s = block_start(s)
        s, ys = jax.lax.scan(step, s, js if block_inputs is None else (js, block_inputs(js)))
        if trace:
            bufs = jax.tree_util.tree_map(
                lambda buf, y: jax.lax.dynamic_update_slice_in_dim(buf, y, b * BLOCK, 0), bufs, ys)
        return s, b + 1, bufs

    def cond(carry):
        s, b, _ = carry
        return (b < n_blocks) & ~jnp.all(s["done"])   # a batch (minor kernel) runs until all stop

    s, _, bufs = jax.lax.while_loop(cond, body, (init, jnp.int32(0), bufs))
    ys = jax.tree_util.tree_map(lambda a: a[:horizon], bufs) if trace else None
    out = (s["l"], s["gamma"], s["n_cov"], ys)
    return (out, s) if return_state else out


def dense_maps(table, scenario, params, loglik, visit_time, last, config):
    """Every π_tar map recomputed from scratch (reference): returns (I, U, Ω_fill, S, score), flat.

    Args:
      loglik: (V, N) accumulated log-likelihoods; visit_time: (V,) first-visit step, or a large
        number for unvisited voxels; last: flat index of ô.
    """
    shape = scenario.shape
    a, b = scenario.task[0], scenario.task[1]
    visited = visit_time < jnp.iinfo(jnp.int32).max
    lp = per.normalize(loglik)
    U = jnp.where(visited, tar.uncertainty(lp), 1.0)
    Om = jnp.where(visited, tar.omega(lp, a, b), 0.5)
    coords = unflatten(jnp.arange(loglik.shape[0]), shape).astype(jnp.float32)
    if config.fill == "nearest":
        diff = coords[:, None, :] - coords[None, :, :]
        d2 = jnp.sum(diff * diff, axis=-1)                         # (V, V)
        d2 = jnp.where(visited[None, :], d2, jnp.inf)
        best = jnp.min(d2, axis=1, keepdims=True)
        # among equidistant visited voxels, the earliest visited
        t = jnp.where(d2 == best, visit_time[None, :], jnp.iinfo(jnp.int32).max)
        src = jnp.argmin(t, axis=1)
        Om_fill = Om[src]
    else:
        Om_fill = Om
    S = tar.saliency(Om_fill.reshape(shape)).reshape(-1)
    lastc = coords[last]
    dv = coords - lastc
    d = jnp.sqrt(jnp.sum(dv * dv, axis=-1)) / tar.d_max(shape)
    I = tar.inhibition(d, params.alpha, params.beta)
    return I, U, Om_fill, S, tar.log_target_posterior(I, U, S, params)


def trial_dense(table: MaterialTable, scenario: Scenario, params: ExploreParams, key: jax.Array,
                config: ExploreConfig = ExploreConfig(), trace: bool = False) -> TrialResult:
    """The same trial as `trial`, recomputing every map densely at every touch (reference kernel)."""
    shape = scenario.shape
    V, N = scenario.materials.size, table.n
    big = jnp.iinfo(jnp.int32).max
    init = dict(loglik=jnp.zeros((V, N), jnp.float32), visit_time=jnp.full((V,), big, jnp.int32),
                covered=jnp.zeros(tuple(s + 2 for s in shape), bool), n_cov=jnp.int32(0),
                l=jnp.int32(0), gamma=jnp.float32(0.0), done=jnp.bool_(False),
                target=flat_index(scenario.start, shape).astype(jnp.int32))

    def step(s, j):
        v = s["target"]
        ec, ll, l, gamma, n_cov, covered, done, active = _touch_common(
            table, scenario, params, key, j, v, s["l"], s["gamma"], s["done"], s["n_cov"], s["covered"])
        loglik = s["loglik"].at[v].add(ll)
        visit_time = s["visit_time"].at[v].min(j)
        score = dense_maps(table, scenario, params, loglik, visit_time, v, config)[-1]
        nxt = _select(score, config, key, j)
        ns = dict(loglik=loglik, visit_time=visit_time, covered=covered, n_cov=n_cov, l=l,
                  gamma=gamma, done=done, target=nxt)
        return ns, ((v, ec, active) if trace else None)

    s, ys = jax.lax.scan(step, init, jnp.arange(config.horizon))
    return _finish(scenario, s["l"], s["gamma"], s["n_cov"], ys, params, trace)


def trials_minor(table: MaterialTable, scenario: Scenario, params: ExploreParams, keys: jax.Array,
                 config: ExploreConfig = ExploreConfig(), trace: bool = False) -> TrialResult:
    """A batch of trials with the batch on the minor axis: maps are (V, B), so every per-voxel
    operation and the argmax reduction vectorise across trials. Same arithmetic as `trial`
    (and `trial_dense`), touch for touch.

    Args:
      params: ExploreParams with leaves of shape (B,).
      keys: (B,) trial keys.

    Returns:
      TrialResult with a leading batch axis (B,).
    """
    shape = scenario.shape
    X, Y, Z = shape
    V, N, B = scenario.materials.size, table.n, keys.shape[0]
    lanes = jnp.arange(B)
    a, b = scenario.task[0], scenario.task[1]
    coords = unflatten(jnp.arange(V, dtype=jnp.int32), shape)                   # (V, 3)
    # log P(I|O) as a function of the integer squared distance, one column per trial
    LI_tab = log_inhibition(params, shape, jnp.arange(max_sq_distance(shape) + 1)[:, None])
    LU_one = tar.log_beta(jnp.float32(1.0), params.beta_U_a, params.beta_U_b)       # (B,)
    nearest = config.fill == "nearest"
    # sensing and the stop-rule bookkeeping are per trial: the shared `_touch_common`, vmapped
    touch = jax.vmap(partial(_touch_common, table, scenario), in_axes=(0, 0, None, 0, 0, 0, 0, 0, 0))

    init = dict(
        loglik=jnp.zeros((V, N, B), jnp.float32),
        LU=jnp.broadcast_to(LU_one, (V, B)).astype(jnp.float32),
        omega_fill=jnp.full((V, B), 0.5, jnp.float32),
        owner=jnp.full((V, B), -1, jnp.int32),
        mindist=jnp.full((V, B), jnp.inf, jnp.float32),
        covered=jnp.zeros((B,) + tuple(s + 2 for s in shape), bool),
        n_cov=jnp.zeros((B,), jnp.int32), l=jnp.zeros((B,), jnp.int32),
        gamma=jnp.zeros((B,), jnp.float32), done=jnp.zeros((B,), bool),
        target=jnp.broadcast_to(flat_index(scenario.start, shape).astype(jnp.int32), (B,)),
    )

    def step(s, j):
        v = s["target"]                                            # (B,)
        ec, ll, l, gamma, n_cov, covered, done, active = touch(
            params, keys, j, v, s["l"], s["gamma"], s["done"], s["n_cov"], s["covered"])
        row = s["loglik"][v, :, lanes] + ll                        # (B, N)
        lp = per.normalize(row)
        Uv, Ov = tar.uncertainty(lp), tar.omega(lp, a, b)
        loglik = s["loglik"].at[v, :, lanes].set(row)
        LU = s["LU"].at[v, lanes].set(tar.log_beta(Uv, params.beta_U_a, params.beta_U_b))
        xyz = coords[v]                                            # (B, 3)
        # squared distances, exact small integers
        dq = coords[:, None, :] - xyz[None, :, :]                  # (V, B, 3)
        d2i = jnp.sum(dq * dq, axis=-1)                            # (V, B) int32
        if nearest:
            d2 = d2i.astype(jnp.float32)
            closer = d2 < s["mindist"]
            owner = jnp.where(closer, v[None, :], s["owner"])
            mindist = jnp.where(closer, d2, s["mindist"])
            omega_fill = jnp.where(owner == v[None, :], Ov[None, :], s["omega_fill"])
        else:
            owner, mindist = s["owner"], s["mindist"]
            omega_fill = s["omega_fill"].at[v, lanes].set(Ov)
        S = tar.saliency(omega_fill.reshape(shape + (B,))).reshape(V, B)
        LI = jnp.take_along_axis(LI_tab, d2i, axis=0)              # (V, B)
        score = LI + LU + tar.log_beta(S, params.beta_S_a, params.beta_S_b)
        best = jnp.max(score, axis=0, keepdims=True)
        tied = score == best
        if config.tie == "random":
            r = jax.vmap(lambda k: jax.random.uniform(jax.random.fold_in(jax.random.fold_in(k, j), 1), (V,)))(keys).T
            tied = tied & (r == jnp.max(jnp.where(tied, r, -1.0), axis=0, keepdims=True))
        nxt = jnp.min(jnp.where(tied, jnp.arange(V, dtype=jnp.int32)[:, None], V), axis=0).astype(jnp.int32)
        ns = dict(loglik=loglik, LU=LU, omega_fill=omega_fill, owner=owner, mindist=mindist,
                  covered=covered, n_cov=n_cov, l=l, gamma=gamma, done=done, target=nxt)
        return ns, ((v, ec, active) if trace else None)

    l, gamma, n_cov, ys = _run_steps(step, init, config.horizon, trace)
    if trace:  # (horizon, B, …) → (B, horizon, …)
        ys = jax.tree_util.tree_map(lambda q: jnp.moveaxis(q, 0, 1), ys)
    return _finish(scenario, l, gamma, n_cov, ys, params, trace)


# ============================================================================ windowed kernel

#: Half-widths (voxels) of the windows searched around ô, level by level; a trial whose window
#: is not proved to hold the argmax goes on to the next level, and after the last to the full grid.
WINDOW_RADII = (6, 14)
#: Safety margin of a window's proof (log units); float rounding of the bound's terms is < 1e-5.
PROOF_MARGIN = 1e-3


def _tile_shape(shape):
    """Tile side per axis: the smallest divisor of the axis with at most 8 tiles along it."""
    return tuple(min(d for d in range(1, s + 1) if s % d == 0 and s // d <= 8) for s in shape)


def log_beta_sup(s, a, b, log_density=tar.log_beta, log_norm=None):
    """max of `log_density(x, a, b)` (`target.log_beta`) over x ∈ [0, s], s ∈ [0, 1] (for a proof).

    (a−1) log x + (b−1) log(1−x) has at most one critical point, x* = (a−1)/(a+b−2), so the
    maximum over an interval is at one of its ends or at x* when x* lies in it. The terms at 0
    and x* take the shape of a and b (one per trial), only the one at s that of s. `log_norm`:
    betaln(a, b), passed on to `log_density`.
    """
    xs = jnp.where(a + b != 2.0, (a - 1.0) / jnp.where(a + b != 2.0, a + b - 2.0, 1.0), 0.0)
    at_xs = jnp.where(xs <= s, log_density(jnp.clip(xs, 0.0, 1.0), a, b, log_norm), -jnp.inf)
    return jnp.maximum(jnp.maximum(log_density(jnp.zeros_like(xs), a, b, log_norm),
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


def widen_tile_bounds(tmax, tmin, tkey, tlo, thi, xyz, tv, H, Ov, first):
    """The `nearest` fill's bounds on max and min Ω over boxes of voxels (tlo, thi: (n, 3)), after
    voxel xyz (first visited at touch tv, Ω now Ov) claimed its cells; tmax, tmin, tkey: (n,) or
    a tile grid.

    A cell c changes only if its new key d²(c, xyz)·H + tv is not above its owner's (`own`);
    every key in a box is at most `tkey`, the box's max key when the bounds were last exact
    (keys only fall). So a box whose nearest cell's key exceeds tkey is untouched, and the others
    widen by Ov. `first`: the trial's first touch, which claims every cell (exact bounds).
    """
    maybe = (box_sq_distance(tlo, thi, xyz) * H + tv <= tkey.reshape(-1)).reshape(tmax.shape)
    tmax = jnp.where(first, Ov, jnp.where(maybe, jnp.maximum(tmax, Ov), tmax))
    tmin = jnp.where(first, Ov, jnp.where(maybe, jnp.minimum(tmin, Ov), tmin))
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


def window_fits(shape, horizon) -> bool:
    """The windowed kernel's ownership key d²·H + t fits in int32 for this grid and horizon."""
    return (max_sq_distance(shape) + 1) * (horizon + 1) < 2**31


def _materialize(x, pred):
    """x, in a buffer of its own: through a conditional, which XLA cannot fuse across.

    `pred` is true at run time (the other branch is never taken). XLA:CPU otherwise fuses a
    gather into a consumer that reads each element several times — the Sobel reads each Ω nine
    times — and re-gathers at every read: 50 ns a voxel instead of 1.
    """
    return jax.lax.cond(pred, lambda q: q, jnp.zeros_like, x)


def _window_level(r, shape):
    """Static layout of the window of half-width r around ô, as a flat block.

    The block is the window plus a one-voxel halo on each spatial axis (z dropped on a
    one-voxel-thick grid), flattened in C order so that every pass over it runs along one long
    minor axis. Entry k of its Sobel (`target.saliency_of_flat`) is at flat block position
    k + Σ strides; entries on the halo's columns are junk and get log P(I|O) = −∞.
    """
    X, Y, Z = shape
    two_d = Z == 1
    sd = 2 if two_d else 3
    rr = tuple(min(r, s - 1) for s in shape)
    outside = [(q + 1) ** 2 for q, s in zip(rr, shape) if q < s - 1]
    Wb = tuple(2 * q + 3 for q in rr[:sd])
    st = tuple(int(np.prod(Wb[i + 1:])) for i in range(sd))
    n_out = int(np.prod(Wb)) - 2 * sum(st)
    idx = np.stack(np.unravel_index(np.arange(n_out) + sum(st), Wb), -1)        # (n_out, sd)
    junk = np.any((idx[:, 1:] == 0) | (idx[:, 1:] == np.asarray(Wb[1:]) - 1), axis=-1)
    off = idx - 1 - np.asarray(rr[:sd])                                          # offset from ô
    if two_d:
        off = np.concatenate([off, np.zeros((n_out, 1), int)], -1)
    return dict(rr=rr, d2_out=min(outside) if outside else None, Wb=Wb, st=st, n_out=n_out,
                od2=np.where(junk, 0, np.sum(off**2, -1)),
                junk=jnp.asarray(junk),
                voff=jnp.asarray((off[:, 0] * Y + off[:, 1]) * Z + off[:, 2], jnp.int32))


def trials_window(table: MaterialTable, scenario: Scenario, params: ExploreParams, keys: jax.Array,
                  config: ExploreConfig = ExploreConfig(), trace: bool = False,
                  radii: tuple = WINDOW_RADII) -> TrialResult:
    """A batch of trials whose argmax is searched in windows around ô and proved (the engine).

    The same trial as `trial` and `trial_dense`, touch for touch. Per touch and trial:
    - sense (a scan block's normal draws drawn at once); the touched voxel's posterior, U, Ω and
      log P(U|O) (log-likelihoods stored by first-visit touch, not by voxel); the nearest-visited
      fill in one pass over the grid, with the key d²·H + (first-visit touch): the smallest key
      owns a voxel (nearest, earliest among equidistant), and on a revisit v's own cells take
      its new Ω;
    - per tile (≤ 8 per axis), an upper bound R̂ on log P(U|O) + log P(S|O,T): the tile's max of
      log P(U|O) plus sup log P(S|O,T) on [0, Ŝ], with Ŝ the range of Ω over the tile and its
      neighbour tiles (S ≤ max Ω − min Ω over a voxel's 3×3×3 neighbourhood) for `nearest`, a
      bound on the tile's max S for `prior` (exact at each scan block's start, raised where a
      touch moved S: `raise_tile_max_saliency`). Under `nearest` the max and min of Ω over each
      tile with its neighbour tiles are bounds: exact at the start of each scan block (`block_start`, with the
      max ownership key there), then widened by the touched voxel's Ω wherever it may have
      claimed a cell (`widen_tile_bounds`: the nearest cell's key not above the max key; the
      first touch claims all). The sup is read from a per-trial table at the grid point
      k/S_BINS just above Ŝ (`sup_bin`; exact at Ŝ = 0), a bound since the sup grows with Ŝ;
    - the score (eq:equationMain) only in the (2r+1)³ window around ô, batched as one flat block
      per trial: Ω gathered with clamped coordinates (the edge replication), its Sobel, log P(U|O)
      from a copy padded with −∞ outside the grid, log P(I|O) of the window's fixed offsets; the
      best voxel, ties to the lowest flat index.
    The window's best is the global argmax when it beats by PROOF_MARGIN every tile's bound
    sup{log P(I|O) beyond the tile's distance from ô and beyond the window} + R̂. Trials not
    proved (or, with random ties, tied in the window) go on to the next, wider window, gathered
    into a few slots (as many rounds of slots as needed), and finally to the full argmax.
    With P(S|O,T)'s b = 1 for every trial (the paper's Beta(3, 1)), log P(S|O,T) skips its zero
    (b − 1)·log(1 − S) term (`target.log_beta_b1`, the same bits).

    Args:
      params: ExploreParams with leaves of shape (B,); keys: (B,) trial keys.
      radii: window half-widths, level by level, increasing (static).

    Returns:
      TrialResult with a leading batch axis (B,); `n_full` (B, levels) counts the touches that
      went past each window level (the last column: to the full grid).
    """
    shape = scenario.shape
    X, Y, Z = shape
    V, N, B = scenario.materials.size, table.n, keys.shape[0]
    H = config.horizon
    a, b = scenario.task[0], scenario.task[1]
    nearest = config.fill == "nearest"
    two_d = Z == 1
    tsh = _tile_shape(shape)
    tlo, thi, T = tile_boxes(shape)
    nlo, nhi, _ = tile_boxes(shape, halo=True)        # each tile with its neighbour tiles
    big = jnp.iinfo(jnp.int32).max
    ax_c = [jnp.arange(s, dtype=jnp.int32) for s in shape]                          # coordinates

    if list(radii) != sorted(radii):
        raise HapjaxError(f"window radii must increase, got {radii}")
    levels = []
    for r in radii:
        levels.append(_window_level(r, shape))
        if levels[-1]["d2_out"] is None:
            break                   # this window always covers the grid: no wider level
    wide_enough = levels[-1]["d2_out"] is None
    # log P(U|O) is kept padded by the widest window's halo, −∞ outside the grid
    pw = tuple(0 if (two_d and i == 2) else q + 1 for i, q in enumerate(levels[-1]["rr"]))
    Psh = tuple(s + 2 * w for s, w in zip(shape, pw))
    pwa = jnp.asarray(pw, jnp.int32)
    # the fill and the ownership keys are (X, Y·Z) per trial: the grid pass runs along whole rows
    # (a flat (V,) layout made XLA re-derive (x, y) from the flat index at every voxel)
    YZ = Y * Z

    # the Beta log-normalisers of P(I|O), P(U|O), P(S|O,T): once per trial, in one call (each
    # call site of betaln compiles to some twenty small XLA kernels)
    nI, nU, nS = betaln(jnp.stack([params.beta_I_a, params.beta_U_a, params.beta_S_a]),
                        jnp.stack([params.beta_I_b, params.beta_U_b, params.beta_S_b]))

    # log P(I|O) is tabled at the squared distances that occur on the grid (1054 of the 4323
    # integers 0..max d² on the paper's grid): `at[k]` is the index of the smallest one ≥ k — k's
    # own where k occurs; otherwise the suffix max from there is the sup over distances ≥ k
    d2_vals = np.unique(np.add.outer(np.add.outer(np.arange(X) ** 2, np.arange(Y) ** 2), np.arange(Z) ** 2))
    at_np = np.searchsorted(d2_vals, np.arange(max_sq_distance(shape) + 1))
    at = jnp.asarray(at_np, jnp.int32)

    def setup(p, nI):
        """Per-trial tables of log P(I|O): by d² (compact, `at`), its suffix max (sup beyond each
        d²), the windows' offsets'."""
        LI_d2 = log_inhibition(p, shape, jnp.asarray(d2_vals), nI)
        LI_sup = jax.lax.cummax(LI_d2, reverse=True)
        wins = tuple(jnp.where(L["junk"], -jnp.inf, LI_d2[at_np[L["od2"]]]) for L in levels)
        return LI_d2, LI_sup, wins

    LI_d2, LI_sup, LI_wins = jax.vmap(setup)(params, nI)
    qS = (params.beta_S_a, params.beta_S_b, nS)                                     # (B,) each
    LU_one = tar.log_beta(jnp.float32(1.0), params.beta_U_a, params.beta_U_b, nU)  # (B,)
    S_b1 = jnp.all(params.beta_S_b == 1.0)
    # the bound R̂'s sup of log P(S|O,T) on [0, Ŝ], read from a per-trial table on a grid of Ŝ
    # (`sup_bin`): per tile a lookup, where three logarithms on a (B, tiles) map ran as scalar
    # code (0.6 µs a trial-touch)
    S_sup = log_beta_sup(jnp.arange(S_BINS + 1, dtype=jnp.float32)[None, :] / S_BINS,
                         qS[0][:, None], qS[1][:, None], log_norm=qS[2][:, None])    # (B, bins + 1)

    def log_S(x, q):
        """log P(S|O,T) of x (K, …) with P(S|O,T)'s parameters q = (a, b, betaln(a, b)), each (K,):
        by `log_beta_b1` when b = 1 for the whole batch. The conditional also keeps the window's
        Sobel and log-density in kernels of their own: with b = 1 fixed statically (no
        conditional) the kernel ran 1.6× slower (78 k vs 126 k touches/s, paired), with
        `log_beta` and no conditional 2.4× slower."""
        a_, b_, n_ = (t[:, None] for t in q)
        return jax.lax.cond(S_b1, lambda x: tar.log_beta_b1(x, a_, b_, n_),
                            lambda x: tar.log_beta(x, a_, b_, n_), x)

    # tiles drop the axes of one tile (a one-voxel-thick grid's z): XLA:CPU vectorises along
    # the minor axis only
    t_axes = [i for i in range(3) if T[i] > 1]
    Tq = tuple(T[i] for i in t_axes)

    def tiles_of(m, red):
        """Per-tile reduction of a map with V voxels (any shape): shape Tq."""
        dims = [q for i in range(3) for q in (T[i], tsh[i])]
        keep = [k for k, q in enumerate(dims) if q > 1 or (k % 2 == 0 and k // 2 in t_axes)]
        inner = tuple(n for n, k in enumerate(keep) if k % 2 == 1)
        return red(m.reshape([dims[k] for k in keep]), axis=inner)

    def with_neighbours(t, red):
        """Each tile's reduction (max or min) together with its neighbour tiles' (those inside).

        Padded with red's identity (∓∞) rather than by edge replication: the same values (a
        tile is its own neighbour), but XLA:CPU emits an edge pad as concatenated slices in
        scalar code (0.86 µs a trial-touch for 36 tiles) and a constant pad as one bounds check.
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

    def update(p, nU, v, j, ll, loglik, LUp, LU_t, fill, own, tfirst, nmax, nmin, nkey):
        """Posterior, U, Ω of the touched voxel; the fill; per tile max log P(U|O) and Ŝ."""
        tv = jnp.minimum(tfirst[v], j)            # v's first visit: its log-likelihood slot
        tfirst = tfirst.at[v].set(tv)
        row = loglik[tv] + ll
        lp = per.normalize(row)
        Uv, Ov = tar.uncertainty(lp), tar.omega(lp, a, b)
        loglik = loglik.at[tv].set(row)
        xyz = unflatten(v, shape)
        LUp = LUp.at[flat_index(xyz + pwa, Psh)].set(tar.log_beta(Uv, p.beta_U_a, p.beta_U_b, nU))
        if nearest:
            d = [(ax_c[i] - xyz[i]) ** 2 for i in range(3)]
            new = (d[0][:, None] + (d[1][:, None] + d[2][None, :]).reshape(1, YZ)) * H + tv
            own = jnp.minimum(own, new)               # d²·H + first visit: the smallest owns
            fill = jnp.where(own == new, Ov, fill)    # claimed: nearer, or v's own cell
            # Ŝ from bounds over each tile and its neighbours, exact at the block's start,
            # widened here: two reductions of the grid per touch were 1.3 µs a trial-touch, and
            # the neighbour range 0.2; once per block they are an eighth of that
            nmax, nmin = widen_tile_bounds(nmax, nmin, nkey, nlo, nhi, xyz, tv, H, Ov, j == 0)
            S_hat = nmax - nmin
        else:
            fill = fill.at[xyz[0], xyz[1] * Z + xyz[2]].set(Ov)
            # the tiles' max S, exact at the block's start, raised where v's change moved S
            # (a full Sobel and tile max per touch were 3.5 µs a trial-touch)
            nmax = raise_tile_max_saliency(nmax, fill.reshape(shape), xyz)
            S_hat = nmax
        ti = xyz // jnp.asarray(tsh)                  # v's tile
        blk = jax.lax.dynamic_slice(LUp.reshape(Psh), ti * jnp.asarray(tsh) + pwa, tsh)
        LU_t = LU_t.at[tuple(ti[i] for i in t_axes)].set(jnp.max(blk))
        return loglik, LUp, LU_t, fill, own, tfirst, nmax, nmin, jnp.clip(S_hat.reshape(-1), 0.0, 1.0)

    def make_window(L):
        rr, d2_out, Wb, st, n_out = L["rr"], L["d2_out"], L["Wb"], L["st"], L["n_out"]
        sd = len(Wb)
        # LUp's padding beyond this block's halo (none along a dropped z axis)
        ext = [0 if (two_d and i == 2) else w - (q + 1) for i, (w, q) in enumerate(zip(pw, rr))]
        lsz = (Wb[0] - 2,) + Wb[1:] + ((1,) if two_d else ())
        lo_ = sum(st) - st[0]

        def window(q, v, LIw, LIs, LUp, R_hat, fill):
            """Batch level (K trials): each one's best window voxel, and whether it is proved."""
            K = v.shape[0]
            xyz = unflatten(v, shape)                                               # (K, 3)
            cl = [jnp.clip(xyz[:, i, None] + jnp.arange(Wb[i]) - rr[i] - 1, 0, shape[i] - 1)
                  for i in range(sd)]                          # edge replication: clamped
            gi = (cl[0] * Y)[:, :, None] + cl[1][:, None, :]
            if not two_d:
                gi = gi[..., None] * Z + cl[2][:, None, None, :]
            # v ≥ 0 always, but XLA cannot know it: the materialising conditional stays
            F = _materialize(jnp.take_along_axis(fill.reshape(K, V), gi.reshape(K, -1), axis=1), v[0] >= 0)
            # log P(U|O) of the block's interior rows (every column: the flat positions line up)
            start = [xyz[:, i] + (1 if i == 0 else 0) + ext[i] for i in range(3)]
            LUb = jax.vmap(lambda m, *s0: jax.lax.dynamic_slice(m.reshape(Psh), s0, lsz))(LUp, *start)
            LUw = LUb.reshape(K, -1)[:, lo_: lo_ + n_out]
            score = LIw + LUw + log_S(tar.saliency_of_flat(F, st), q)
            best = jnp.max(score, axis=1, keepdims=True)
            tied = score == best
            nxt = jnp.min(jnp.where(tied, v[:, None] + L["voff"], V), axis=1).astype(jnp.int32)
            if d2_out is None:
                proved = jnp.ones((K,), bool)
            else:   # every tile with voxels outside the window
                rra, c = jnp.asarray(rr), xyz[:, None]
                inside = jnp.all((tlo >= c - rra) & (thi <= c + rra), axis=-1)
                d2t = jnp.maximum(box_sq_distance(tlo, thi, c), d2_out)
                bound = jnp.max(jnp.where(inside, -jnp.inf, jnp.take_along_axis(LIs, at[d2t], axis=1) + R_hat), axis=1)
                proved = best[:, 0] > bound + PROOF_MARGIN
            if config.tie == "random":
                proved = proved & (jnp.sum(tied, axis=1) == 1)
            return nxt, proved
        return window

    def full(q, key, j, v, LId2, LUp, fill):
        """The full argmax (as `trial`), one trial; q: P(S|O,T)'s (a, b, betaln(a, b))."""
        xyz = unflatten(v, shape)
        d = [(ax_c[i] - xyz[i]) ** 2 for i in range(3)]
        LI = LId2[at[(d[0][:, None, None] + d[1][None, :, None] + d[2][None, None, :]).reshape(-1)]]
        S = tar.saliency(fill.reshape(shape)).reshape(-1)
        LU = jax.lax.slice(LUp.reshape(Psh), pw, tuple(w + s for w, s in zip(pw, shape))).reshape(-1)
        score = LI + LU + tar.log_beta(S, *q)
        return _select(score, config, key, j), jnp.bool_(True)

    windows = [make_window(L) for L in levels]
    vfull = jax.vmap(full, in_axes=(0, 0, None, 0, 0, 0, 0))
    vupdate = jax.vmap(update, in_axes=(0, 0, 0, None, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0))
    touch = jax.vmap(partial(_touch_common, table, scenario), in_axes=(0, 0, None, 0, 0, 0, 0, 0, 0, 0))
    # slots of the wider levels: fewer and fewer trials get that far
    n_more = len(levels) - 1 + (0 if wide_enough else 1)
    # (2 % of `nearest` touches and a third of `prior` ones pass the first level on the paper's
    # scenarios: B/16 slots for `nearest` ran 10 % faster than B/8, which `prior` keeps)
    slots = [min(B, max(2, B // ((16 if nearest else 8) * 4**i))) for i in range(n_more)]

    def block_normals(js):
        """A scan block's draws (BLOCK, B, 2), in one batched call rather than one per touch."""
        return jax.vmap(lambda j: jax.vmap(lambda k: touch_normals(k, j))(keys))(js)

    def refine(fn, args, nxt, bad, K):
        """Re-select the `bad` trials with `fn` (batched over its args), K at a time in slots.

        Returns the new targets and which of them `fn` did not prove either. A loop over slot
        batches (none when no trial is bad) keeps one compiled copy of `fn`.
        """
        def body(c):
            nxt, todo, still = c
            # the first K todo trials, in order (B where fewer): one top_k, where jnp.nonzero's
            # cumulative sum and scatter are some eight XLA kernels in each refine loop
            rank, ids = jax.lax.top_k(jnp.where(todo, B - jnp.arange(B, dtype=jnp.int32), 0), K)
            ids = jnp.where(rank > 0, ids, B)
            sub = jax.tree_util.tree_map(lambda x: jnp.take(x, ids, axis=0, mode="clip"), args)
            got, ok = fn(*sub)
            return (nxt.at[ids].set(got, mode="drop"), todo.at[ids].set(False, mode="drop"),
                    still.at[ids].set(~ok, mode="drop"))

        nxt, _, still = jax.lax.while_loop(lambda c: jnp.any(c[1]), body, (nxt, bad, jnp.zeros_like(bad)))
        return nxt, still

    in_grid = jnp.pad(jnp.ones(shape, bool), [(w, w) for w in pw]).reshape(-1)
    init = dict(
        loglik=jnp.zeros((B, -(-H // BLOCK) * BLOCK, N), jnp.float32),     # by first-visit touch
        LU=jnp.where(in_grid[None, :], LU_one[:, None], -jnp.inf).astype(jnp.float32),
        LU_t=jnp.broadcast_to(LU_one.reshape((B,) + (1,) * len(Tq)), (B,) + Tq).astype(jnp.float32),
        nmax=jnp.full((B,) + Tq, 0.5, jnp.float32), nmin=jnp.full((B,) + Tq, 0.5, jnp.float32),
        nkey=jnp.full((B,) + Tq, big, jnp.int32),
        fill=jnp.full((B, X, YZ), 0.5, jnp.float32),
        own=jnp.full((B, X, YZ), big, jnp.int32),
        tfirst=jnp.full((B, V), big, jnp.int32),
        covered=jnp.zeros((B,) + tuple(s + 2 for s in shape), bool),
        n_cov=jnp.zeros((B,), jnp.int32), l=jnp.zeros((B,), jnp.int32),
        gamma=jnp.zeros((B,), jnp.float32), done=jnp.zeros((B,), bool),
        target=jnp.broadcast_to(flat_index(scenario.start, shape).astype(jnp.int32), (B,)),
        n_full=jnp.zeros((B, max(n_more, 1)), jnp.int32),
    )

    def step(s, jz):
        j, z = jz
        v = s["target"]
        ec, ll, l, gamma, n_cov, covered, done, active = touch(
            params, keys, j, v, s["l"], s["gamma"], s["done"], s["n_cov"], s["covered"], z)
        loglik, LU, LU_t, fill, own, tfirst, nmax, nmin, S_hat = vupdate(
            params, nU, v, j, ll, s["loglik"], s["LU"], s["LU_t"], s["fill"], s["own"], s["tfirst"],
            s["nmax"], s["nmin"], s["nkey"])
        R_hat = LU_t.reshape(B, -1) + jnp.take_along_axis(S_sup, sup_bin(S_hat), axis=1)
        nxt, proved = windows[0](qS, v, LI_wins[0], LI_sup, LU, R_hat, fill)
        bad = ~proved & ~done             # a stopped trial's next target is never touched
        passed = []
        for i in range(1, len(levels)):
            passed.append(bad)
            nxt, bad = refine(windows[i], (qS, v, LI_wins[i], LI_sup, LU, R_hat, fill), nxt, bad,
                              slots[i - 1])
        if not wide_enough:
            passed.append(bad)
            nxt, bad = refine(lambda *q: vfull(q[0], q[1], j, *q[2:]), (qS, keys, v, LI_d2, LU, fill),
                              nxt, bad, slots[-1])
        n_full = s["n_full"] + (jnp.stack(passed, -1).astype(jnp.int32) if passed else 0)
        ns = dict(loglik=loglik, LU=LU, LU_t=LU_t, fill=fill, own=own, tfirst=tfirst,
                  nmax=nmax, nmin=nmin, nkey=s["nkey"],
                  covered=covered, n_cov=n_cov, l=l, gamma=gamma, done=done, target=nxt, n_full=n_full)
        return ns, ((v, ec, active) if trace else None)

    def block_start(s):
        """Exact max and min of Ω and max ownership key over each tile and its neighbour tiles,
        at each scan block's start."""
        if not nearest:      # `prior`: the exact tile max of S
            S = jax.vmap(lambda f: tiles_of(tar.saliency(f.reshape(shape)), jnp.max))(s["fill"])
            return dict(s, nmax=S)
        tm = jax.vmap(lambda f, o: (with_neighbours(tiles_of(f, jnp.max), jnp.maximum),
                                    with_neighbours(tiles_of(f, jnp.min), jnp.minimum),
                                    with_neighbours(tiles_of(o, jnp.max), jnp.maximum)))
        nmax, nmin, nkey = tm(s["fill"], s["own"])
        return dict(s, nmax=nmax, nmin=nmin, nkey=nkey)

    (l, gamma, n_cov, ys), s = _run_steps(step, init, config.horizon, trace, return_state=True,
                                          block_inputs=block_normals, block_start=block_start)
    if trace:  # (horizon, B, …) → (B, horizon, …)
        ys = jax.tree_util.tree_map(lambda q: jnp.moveaxis(q, 0, 1), ys)
    res = _finish(scenario, l, gamma, n_cov, ys, params, trace)
    return dataclasses.replace(res, n_full=s["n_full"])


#: "fast" (the engine): `trials_window`, windowed argmax with proof; "incremental": `trial`, the
#: per-trial incremental kernel with a full-grid argmax, vmapped; "minor": the same with the batch
#: on the minor axis (`trials_minor`); "dense": the reference (`trial_dense`). All give the same
#: trials touch for touch.
KERNEL_NAMES = ("fast", "incremental", "minor", "dense")
_VMAPPED = {"incremental": trial, "dense": trial_dense}


@partial(jax.jit, static_argnames=("config", "trace", "kernel", "mesh"))
def run_batch(table: MaterialTable, scenario: Scenario, params: ExploreParams, keys: jax.Array,
              config: ExploreConfig = ExploreConfig(), trace: bool = False,
              kernel: str = "fast", mesh=None) -> TrialResult:
    """vmap of one trial over a batch: `params` leaves and `keys` share the leading axis (B,).

    Args:
      params: ExploreParams whose leaves have shape (B,) (one setting per batch element).
      keys: (B,) trial keys, each fold_in(fold_in(seed, setting), trial).
      mesh: a one-axis `jax.sharding.Mesh` over which params and keys are sharded (B a multiple
        of its size), or None. The fast kernel then runs under `shard_map`: each device its own
        slice of the batch, with its own window proofs and slots, no collectives per touch
        (left to the SPMD partitioner, the batch-level slot logic synchronises the devices at
        every touch). The other kernels are per-trial vmaps and are partitioned as they are.
    """
    if kernel not in KERNEL_NAMES:
        raise HapjaxError(f"kernel={kernel!r} is not allowed (allowed: {', '.join(KERNEL_NAMES)})")
    if kernel == "fast" and not window_fits(scenario.shape, config.horizon):
        kernel = "incremental"       # the ownership key would overflow int32: same trials, slower
    if kernel == "fast":
        fn = partial(trials_window, table, scenario, config=config, trace=trace)
        if mesh is not None and mesh.size > 1:
            spec = jax.sharding.PartitionSpec(mesh.axis_names[0])
            fn = jax.shard_map(fn, mesh=mesh, in_specs=(spec, spec), out_specs=spec, check_vma=False)
        return fn(params, keys)
    if kernel == "minor":
        return trials_minor(table, scenario, params, keys, config, trace)
    f = _VMAPPED[kernel]
    return jax.vmap(lambda p, k: f(table, scenario, p, k, config, trace))(params, keys)


def trial_keys(seed: int, trial_ids, setting: int = 0) -> jax.Array:
    """Keys of trials `trial_ids` of setting `setting`: fold_in(fold_in(key(seed), setting), t)."""
    base = jax.random.fold_in(jax.random.key(seed), setting)
    return jax.vmap(lambda t: jax.random.fold_in(base, t))(jnp.asarray(trial_ids, jnp.uint32))


def broadcast_params(params: ExploreParams, n: int) -> ExploreParams:
    p = params.as_arrays()
    return jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (n,) + x.shape), p)
