"""The dense reference kernel: every π_tar map recomputed from the accumulated log-likelihoods and
the path at every touch. Slow (a V × V distance matrix per touch) and plain: the kernels-agree
tests hold every other kernel to it, and the animation replays trials through `dense_maps`."""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp

from hapjax.engine.kernels.common import (
    TrialResult,
    _finish,
    _select,
    _touch_common,
    flat_index,
    log_inhibition,
    unflatten,
)
from hapjax.model import perception as per
from hapjax.model import target as tar
from hapjax.model.config import ExploreConfig
from hapjax.model.materials import MaterialTable
from hapjax.model.params import ExploreParams
from hapjax.model.policies import pick, policy_saliency
from hapjax.model.readings import K_NEAREST, ReadingInputs, as_maps, get_reading, kept_nearest
from hapjax.model.scenarios import Scenario


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class DenseState:
    """The carry of one dense trial: the evidence and the path, nothing derived."""

    loglik: jax.Array      # (V, N) accumulated log-likelihoods
    visit_time: jax.Array  # (V,) first-visit touch, int32 max while unvisited
    covered: jax.Array
    n_cov: jax.Array
    l: jax.Array
    gamma: jax.Array
    done: jax.Array
    target: jax.Array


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
    if config.reading == "nearest":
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
    d2 = jnp.sum(dv * dv, axis=-1)                                 # exact integers
    I = tar.inhibition(jnp.sqrt(d2) / tar.d_max(shape), params.alpha, params.beta)   # for display
    score = (log_inhibition(params, shape, d2) + tar.log_beta(U, params.beta_U_a, params.beta_U_b)
             + tar.log_beta(S, params.beta_S_a, params.beta_S_b))
    return I, U, Om_fill, S, score


def _k_nearest(d2, visit_time, k):
    """(K, V) the K = K_NEAREST nearest visited voxels of every voxel from the (V, V) squared
    distances (inf to unvisited voxels), earliest visited first on ties, −1 (inf) where fewer are
    visited: k rounds of a lexicographic argmin (`readings.kept_nearest`: K_NEAREST or 0); the
    rounds beyond k are left at −1."""
    V = d2.shape[0]
    big = jnp.iinfo(jnp.int32).max
    kn = [jnp.full((V,), -1, jnp.int32)] * K_NEAREST
    kd = [jnp.full((V,), jnp.inf, jnp.float32)] * K_NEAREST
    for r in range(min(k, K_NEAREST)):
        m = jnp.min(d2, axis=1)
        u = jnp.argmin(jnp.where(d2 == m[:, None], visit_time[None, :], big), axis=1).astype(jnp.int32)
        kn[r], kd[r] = jnp.where(jnp.isfinite(m), u, -1), m
        d2 = d2.at[jnp.arange(V), u].set(jnp.inf)
    return jnp.stack(kn), jnp.stack(kd)


def dense_inputs(scenario, loglik, visit_time, last, horizon, k: int = K_NEAREST) -> ReadingInputs:
    """A reading's inputs recomputed from the evidence and the path alone (reference for the
    generic kernel's incremental bookkeeping). `k`: how many of the K nearest to rank
    (`readings.kept_nearest`; 0 leaves them at −1 and inf)."""
    shape = scenario.shape
    V, N = loglik.shape
    big = jnp.iinfo(jnp.int32).max
    a, b = scenario.task[0], scenario.task[1]
    visited = visit_time < big
    lp = jnp.where(visited[:, None], per.normalize(loglik), -jnp.log(jnp.float32(N)))
    coords = unflatten(jnp.arange(V, dtype=jnp.int32), shape)
    diff = coords[:, None, :] - coords[None, :, :]
    d2 = jnp.where(visited[None, :], jnp.sum(diff * diff, axis=-1).astype(jnp.float32), jnp.inf)
    best = jnp.min(d2, axis=1, keepdims=True)
    t = jnp.where(d2 == best, visit_time[None, :], big)
    order = jnp.argsort(jnp.where(visited, visit_time, big), stable=True)[:horizon].astype(jnp.int32)
    n_vis = jnp.sum(visited).astype(jnp.int32)
    near = jnp.argmin(t, axis=1).astype(jnp.int32)
    kn, kd2 = _k_nearest(d2, visit_time, k)
    return ReadingInputs(
        log_post=lp, omega=jnp.where(visited, tar.omega(lp, a, b), 0.5),
        U=jnp.where(visited, tar.uncertainty(lp), 1.0), visited=visited, first_visit=visit_time,
        nearest=near, d2_nearest=best[:, 0], log_post_nearest=lp[near], post_nearest=jnp.exp(lp[near]).T,
        knearest=kn, d2_knearest=kd2,
        path=jnp.where(jnp.arange(horizon) < n_vis, order, -1), n_visited=n_vis, last=last,
        coords=coords, task=jnp.stack([a, b]).astype(jnp.int32), shape=shape)


def dense_next(scenario, params, loglik, visit_time, last, covered, key, j, config):
    """The next target under any reading and policy, every map recomputed: (target, finite)."""
    shape = scenario.shape
    x = dense_inputs(scenario, loglik, visit_time, last, config.horizon, kept_nearest(config.reading))
    maps = as_maps(get_reading(config.reading)(x, params))
    S = policy_saliency(maps.omega, maps.S, shape, config.policy)
    dv = (x.coords - x.coords[last]).astype(jnp.float32)
    LI = log_inhibition(params, shape, jnp.sum(dv * dv, axis=-1))
    return pick(params, config, shape, LI, maps.omega, maps.U, S, x, covered, scenario.benchmark.reshape(-1),
                key, j)


def trial_dense(table: MaterialTable, scenario: Scenario, params: ExploreParams, key: jax.Array,
                config: ExploreConfig = ExploreConfig(), trace: bool = False) -> TrialResult:
    """The same trial as `trial`, recomputing every map densely at every touch (reference kernel)."""
    shape = scenario.shape
    V, N = scenario.materials.size, table.n
    big = jnp.iinfo(jnp.int32).max
    init = DenseState(loglik=jnp.zeros((V, N), jnp.float32), visit_time=jnp.full((V,), big, jnp.int32),
                      covered=jnp.zeros(tuple(s + 2 for s in shape), bool), n_cov=jnp.int32(0),
                      l=jnp.int32(0), gamma=jnp.float32(0.0), done=jnp.bool_(False),
                      target=flat_index(scenario.start, shape).astype(jnp.int32))

    def step(s, j):
        v = s.target
        ec, ll, l, gamma, n_cov, covered, done, active = _touch_common(
            table, scenario, params, key, j, v, s.l, s.gamma, s.done, s.n_cov, s.covered)
        loglik = s.loglik.at[v].add(ll)
        visit_time = s.visit_time.at[v].min(j)
        if config.fast:
            score = dense_maps(table, scenario, params, loglik, visit_time, v, config)[-1]
            nxt = _select(score, config, key, j)
        else:
            nxt, _ = dense_next(scenario, params, loglik, visit_time, v, covered, key, j, config)
        ns = DenseState(loglik=loglik, visit_time=visit_time, covered=covered, n_cov=n_cov, l=l,
                        gamma=gamma, done=done, target=nxt)
        return ns, ((v, ec, active) if trace else None)

    s, ys = jax.lax.scan(step, init, jnp.arange(config.horizon))
    return _finish(scenario, s.l, s.gamma, s.n_cov, ys, params, trace)


