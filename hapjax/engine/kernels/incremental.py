"""The incremental kernel: one trial, updating only what a touch changes, argmax over the whole grid.

The touched voxel's posterior, U and Ω; the `nearest` fill by a strict-distance test against one
precomputed offset table; log P(I|O) as a slice of a precomputed table over all offsets. Used
where the window kernel's ownership key would overflow (`window_fits`) and as a reference."""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp

from hapjax.engine.kernels.common import (
    TrialResult,
    _finish,
    _run_steps,
    _select,
    _touch_common,
    _window_at,
    flat_index,
    log_inhibition_table,
    offsets_sq,
    unflatten,
)
from hapjax.model import perception as per
from hapjax.model import target as tar
from hapjax.model.config import ExploreConfig
from hapjax.model.materials import MaterialTable
from hapjax.model.params import ExploreParams
from hapjax.model.scenarios import Scenario


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class IncrementalState:
    """The carry of one trial: flat (V,) maps and the stop-rule bookkeeping."""

    loglik: jax.Array      # (V, N) accumulated log-likelihoods
    LU: jax.Array          # (V,) log P(U|O), U = 1 while unvisited
    omega_fill: jax.Array  # (V,) Ω as the saliency reads it
    owner: jax.Array       # (V,) nearest visited voxel (−1: none yet)
    mindist: jax.Array     # (V,) its squared distance
    covered: jax.Array     # (X+2, Y+2, Z+2) benchmark voxels covered, padded grid
    n_cov: jax.Array
    l: jax.Array
    gamma: jax.Array
    done: jax.Array
    target: jax.Array      # the next touch (flat index)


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
    nearest = config.reading == "nearest"

    init = IncrementalState(
        loglik=jnp.zeros((V, N), jnp.float32), LU=jnp.full((V,), LU_one, jnp.float32),
        omega_fill=jnp.full((V,), 0.5, jnp.float32), owner=jnp.full((V,), -1, jnp.int32),
        mindist=jnp.full((V,), jnp.inf, jnp.float32), covered=jnp.zeros(tuple(s + 2 for s in shape), bool),
        n_cov=jnp.int32(0), l=jnp.int32(0), gamma=jnp.float32(0.0), done=jnp.bool_(False),
        target=flat_index(scenario.start, shape).astype(jnp.int32),
    )

    def step(s, j):
        v = s.target
        ec, ll, l, gamma, n_cov, covered, done, active = _touch_common(
            table, scenario, params, key, j, v, s.l, s.gamma, s.done, s.n_cov, s.covered)
        row = s.loglik[v] + ll
        lp = per.normalize(row)
        Uv, Ov = tar.uncertainty(lp), tar.omega(lp, a, b)
        loglik = s.loglik.at[v].set(row)
        LU = s.LU.at[v].set(tar.log_beta(Uv, params.beta_U_a, params.beta_U_b))
        xyz = unflatten(v, shape)
        if nearest:
            d2 = _window_at(d2_table, xyz, shape).reshape(-1)
            closer = d2 < s.mindist             # strict: equidistant keeps the earlier visit
            owner = jnp.where(closer, v, s.owner)
            mindist = jnp.where(closer, d2, s.mindist)
            omega_fill = jnp.where(owner == v, Ov, s.omega_fill)
        else:
            owner, mindist = s.owner, s.mindist
            omega_fill = s.omega_fill.at[v].set(Ov)
        S = tar.saliency(omega_fill.reshape(shape)).reshape(-1)
        LI = _window_at(LI_table, xyz, shape).reshape(-1)
        score = LI + LU + tar.log_beta(S, params.beta_S_a, params.beta_S_b)
        nxt = _select(score, config, key, j)
        ns = IncrementalState(loglik=loglik, LU=LU, omega_fill=omega_fill, owner=owner, mindist=mindist,
                              covered=covered, n_cov=n_cov, l=l, gamma=gamma, done=done, target=nxt)
        return ns, ((v, ec, active) if trace else None)

    return _finish(scenario, *_run_steps(step, init, config.horizon, trace), params, trace)
