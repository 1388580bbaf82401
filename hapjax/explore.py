"""The exploration trial: π_per and π_tar in an action–perception loop, one `lax.scan` per trial.

Two kernels compute the same trial:
- `trial` (the engine): updates only what a touch changes — the touched voxel's posterior, U
  and Ω, the nearest-visited fill by a strict-distance test against one precomputed offset
  table, coverage in the 3×3×3 window — and reads I as a slice of a precomputed table of
  log P(I|O) over all offsets.
- `trial_dense` (the reference): recomputes every map from the accumulated log-likelihoods
  and the path at every touch. Tests require both to give the same path touch for touch.

Both are pure and vmapped over trials (keys by `fold_in(key, trial)`) and over parameters.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial

import jax
import jax.numpy as jnp

from hapjax import perception as per
from hapjax import target as tar
from hapjax.materials import MaterialTable
from hapjax.params import ExploreConfig, ExploreParams
from hapjax.scenarios import Scenario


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


def log_inhibition_table(params: ExploreParams, shape):
    """log P(I|O) for every offset, I from eq:inhibition_level_cell_v: (2X−1, 2Y−1, 2Z−1)."""
    d = jnp.sqrt(offsets_sq(shape)) / tar.d_max(shape)
    I = tar.inhibition(d, params.alpha, params.beta)
    return tar.log_beta(I, params.beta_I_a, params.beta_I_b)


def _touch_common(table, scenario, params, key, j, v, l, gamma, done, n_cov, covered):
    """Sense at v, update stop-rule bookkeeping. Returns (ec, ll, l, gamma, n_cov, covered, done, active)."""
    shape = scenario.shape
    active = ~done
    m = scenario.materials.reshape(-1)[v]
    ec = per.sense(jax.random.fold_in(key, j), table, m, params.noise)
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
        res = TrialResult(l=l, gamma=gamma, gamma_per_l=gamma / lf, covered=covered,
                          path=v, e=ec[..., 0], c=ec[..., 1], active=active)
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


def _run_steps(step, init, horizon, trace):
    """Run `step` for `horizon` touches in scan blocks of BLOCK, leaving early once done.

    Returns (l, gamma, n_cov, ys) with ys the per-touch outputs truncated to `horizon`.
    """
    n_blocks = -(-horizon // BLOCK)
    if trace:
        _, y0 = jax.eval_shape(step, init, jnp.int32(0))
        bufs = jax.tree_util.tree_map(lambda a: jnp.zeros((n_blocks * BLOCK,) + a.shape, a.dtype), y0)
    else:
        bufs = None

    def body(carry):
        s, b, bufs = carry
        s, ys = jax.lax.scan(step, s, b * BLOCK + jnp.arange(BLOCK))
        if trace:
            bufs = jax.tree_util.tree_map(
                lambda buf, y: jax.lax.dynamic_update_slice_in_dim(buf, y, b * BLOCK, 0), bufs, ys)
        return s, b + 1, bufs

    def cond(carry):
        s, b, _ = carry
        return (b < n_blocks) & ~jnp.all(s["done"])   # a batch (minor kernel) runs until all stop

    s, _, bufs = jax.lax.while_loop(cond, body, (init, jnp.int32(0), bufs))
    ys = jax.tree_util.tree_map(lambda a: a[:horizon], bufs) if trace else None
    return s["l"], s["gamma"], s["n_cov"], ys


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
    d2max = (X - 1) ** 2 + (Y - 1) ** 2 + (Z - 1) ** 2
    # log P(I|O) as a function of the integer squared distance, one column per trial
    d = jnp.sqrt(jnp.arange(d2max + 1, dtype=jnp.float32))[:, None] / tar.d_max(shape)
    LI_tab = tar.log_beta(tar.inhibition(d, params.alpha, params.beta), params.beta_I_a, params.beta_I_b)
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


#: "fast": per-trial incremental kernel, vmapped (batch-major); "minor": the same arithmetic with
#: the batch on the minor axis (`trials_minor`); "dense": the reference.
KERNELS = {"fast": trial, "dense": trial_dense}


@partial(jax.jit, static_argnames=("config", "trace", "kernel"))
def run_batch(table: MaterialTable, scenario: Scenario, params: ExploreParams, keys: jax.Array,
              config: ExploreConfig = ExploreConfig(), trace: bool = False,
              kernel: str = "fast") -> TrialResult:
    """vmap of one trial over a batch: `params` leaves and `keys` share the leading axis (B,).

    Args:
      params: ExploreParams whose leaves have shape (B,) (one setting per batch element).
      keys: (B,) trial keys, each fold_in(fold_in(seed, setting), trial).
    """
    if kernel == "minor":
        return trials_minor(table, scenario, params, keys, config, trace)
    f = KERNELS[kernel]
    return jax.vmap(lambda p, k: f(table, scenario, p, k, config, trace))(params, keys)


def trial_keys(seed: int, trial_ids, setting: int = 0) -> jax.Array:
    """Keys of trials `trial_ids` of setting `setting`: fold_in(fold_in(key(seed), setting), t)."""
    base = jax.random.fold_in(jax.random.key(seed), setting)
    return jax.vmap(lambda t: jax.random.fold_in(base, t))(jnp.asarray(trial_ids, jnp.uint32))


def broadcast_params(params: ExploreParams, n: int) -> ExploreParams:
    p = params.as_arrays()
    return jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (n,) + x.shape), p)
