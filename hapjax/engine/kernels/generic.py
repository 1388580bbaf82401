"""The generic kernel: one trial under any reading and any policy, argmax over the whole grid.

Per touch it updates what the touch changed — the touched voxel's posterior, Ω and U, its first
visit and place on the path, the nearest-visited bookkeeping by a strict-distance test against
one precomputed offset table (as `incremental.trial`) — then calls the reading
(`hapjax.model.readings`) for the maps, scores them and lets the policy (`hapjax.model.policies`)
pick the next touch. With `nearest` or `prior` and `pi_tar` it gives the window kernel's trials
touch for touch (tested); the window kernel is the faster path for those.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import jax
import jax.numpy as jnp

from hapjax.engine.kernels.common import (
    TrialResult,
    _finish,
    _materialize,
    _run_steps,
    _touch_common,
    _window_at,
    flat_index,
    log_inhibition_table,
    offsets_sq,
    unflatten,
)
from hapjax.model import perception as per
from hapjax.model import target as tar
from hapjax.model.materials import MaterialTable
from hapjax.model.params import ExploreConfig, ExploreParams
from hapjax.model.policies import get_policy, pick, policy_saliency
from hapjax.model.readings import BIG, ReadingInputs, as_maps, get_reading
from hapjax.model.scenarios import Scenario


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class GenericState:
    """The carry of one trial: the evidence, each voxel's own maps, the path, the stop rule."""

    loglik: jax.Array       # (V, N) accumulated log-likelihoods
    log_post: jax.Array     # (V, N) normalised log posteriors (uniform while unvisited)
    omega: jax.Array        # (V,) own Ω
    U: jax.Array            # (V,) own U
    first_visit: jax.Array  # (V,) int32
    owner: jax.Array        # (V,) nearest visited voxel (−1 before the first touch)
    mindist: jax.Array      # (V,) its squared distance
    path: jax.Array         # (H,) distinct visited voxels in first-visit order, −1 beyond
    n_visited: jax.Array
    covered: jax.Array      # (X+2, Y+2, Z+2) benchmark voxels covered, padded grid
    n_cov: jax.Array
    l: jax.Array
    gamma: jax.Array
    done: jax.Array
    target: jax.Array
    bad: jax.Array          # a touch's reading gave a non-finite map


def trials_generic(table: MaterialTable, scenario: Scenario, params: ExploreParams, keys: jax.Array,
                   config: ExploreConfig = ExploreConfig(), trace: bool = False) -> TrialResult:
    """A batch of trials (SPEC "Exploration trial") under `config.reading` and `config.policy`.

    Each touch is three per-trial stages, vmapped, with the batch in between: `touch_and_read`
    (sense, the touched voxel's update, the reading's inputs), `read` (the reading's maps) and
    `score_and_pick` (S, the log densities, the policy). Inputs and maps cross between them
    through `_materialize`, whose predicate (the touch index) is unbatched at that level; under a
    vmap of the whole trial it would be batched, the conditional a select, and XLA would fuse
    the gathers into their consumers.

    Args:
      params: ExploreParams with leaves of shape (B,); keys: (B,) trial keys.

    Returns:
      TrialResult with a leading batch axis (B,); `n_full` (B, 1) is 1 where a reading's map was
      not finite at some touch (`simulate` reports it).
    """
    shape = scenario.shape
    V, N, H, B = scenario.materials.size, table.n, config.horizon, keys.shape[0]
    a, b = scenario.task[0], scenario.task[1]
    reading = get_reading(config.reading)
    get_policy(config.policy)                 # a bad name fails before tracing the trial
    d2_table = offsets_sq(shape)
    coords = unflatten(jnp.arange(V, dtype=jnp.int32), shape)
    bench = scenario.benchmark.reshape(-1)
    LI_tables = jax.vmap(lambda p: log_inhibition_table(p, shape))(params)

    def one(x):
        return jnp.broadcast_to(x, (B,) + jnp.shape(x))

    init = GenericState(
        loglik=one(jnp.zeros((V, N), jnp.float32)), log_post=one(jnp.full((V, N), -jnp.log(jnp.float32(N)))),
        omega=one(jnp.full((V,), 0.5, jnp.float32)), U=one(jnp.ones((V,), jnp.float32)),
        first_visit=one(jnp.full((V,), BIG, jnp.int32)), owner=one(jnp.full((V,), -1, jnp.int32)),
        mindist=one(jnp.full((V,), jnp.inf, jnp.float32)), path=one(jnp.full((H,), -1, jnp.int32)),
        n_visited=one(jnp.int32(0)), covered=one(jnp.zeros(tuple(s + 2 for s in shape), bool)),
        n_cov=one(jnp.int32(0)), l=one(jnp.int32(0)), gamma=one(jnp.float32(0.0)), done=one(jnp.bool_(False)),
        target=one(flat_index(scenario.start, shape).astype(jnp.int32)), bad=one(jnp.bool_(False)))

    def touch_and_read(p, key, j, s: GenericState):
        """One trial: sense at the target, update the touched voxel and the nearest-visited
        bookkeeping, and gather the reading's inputs."""
        v = s.target
        ec, ll, l, gamma, n_cov, covered, done, active = _touch_common(
            table, scenario, p, key, j, v, s.l, s.gamma, s.done, s.n_cov, s.covered)
        row = s.loglik[v] + ll
        lp = per.normalize(row)
        new_visit = s.first_visit[v] == BIG
        k = jnp.minimum(s.n_visited, H - 1)
        d2 = _window_at(d2_table, unflatten(v, shape), shape).reshape(-1)
        closer = d2 < s.mindist                 # strict: equidistant keeps the earlier visit
        s = GenericState(
            loglik=s.loglik.at[v].set(row), log_post=s.log_post.at[v].set(lp),
            omega=s.omega.at[v].set(tar.omega(lp, a, b)), U=s.U.at[v].set(tar.uncertainty(lp)),
            first_visit=s.first_visit.at[v].min(j), owner=jnp.where(closer, v, s.owner),
            mindist=jnp.where(closer, d2, s.mindist), path=s.path.at[k].set(jnp.where(new_visit, v, s.path[k])),
            n_visited=s.n_visited + new_visit.astype(jnp.int32), covered=covered, n_cov=n_cov, l=l,
            gamma=gamma, done=done, target=v, bad=s.bad)
        near = jnp.maximum(s.owner, 0)
        x = ReadingInputs(log_post=s.log_post, omega=s.omega, U=s.U, visited=s.first_visit < BIG,
                          first_visit=s.first_visit, nearest=near, d2_nearest=s.mindist,
                          log_post_nearest=s.log_post[near], path=s.path, n_visited=s.n_visited, last=v,
                          coords=coords, task=jnp.stack([a, b]).astype(jnp.int32), shape=shape)
        return s, ec, active, x

    def read(p, x: ReadingInputs):
        maps = as_maps(reading(x, p))
        S = maps.S if maps.S is not None else jnp.zeros((0,), jnp.float32)
        return maps.omega.astype(jnp.float32), maps.U.astype(jnp.float32), S.astype(jnp.float32)

    def saliency_and_inhibition(LI_table, s: GenericState, maps):
        """One trial: the S the policy scores and log P(I|O) around ô."""
        omega_map, _, S = maps
        S = policy_saliency(omega_map, S if S.shape[0] == V else None, shape, config.policy)
        return S, _window_at(LI_table, unflatten(s.target, shape), shape).reshape(-1)

    def score_and_pick(p, key, j, s: GenericState, active, maps, S, LI):
        """One trial: the log densities and the policy's pick."""
        omega_map, U_map, _ = maps
        nxt, finite = pick(p, config, shape, LI, omega_map, U_map, S, s.first_visit < BIG, s.covered, bench,
                           coords, s.target, key, j)
        return dataclasses.replace(s, target=nxt, bad=s.bad | (active & ~finite))

    def step(s: GenericState, j):
        v = s.target
        s, ec, active, x = jax.vmap(touch_and_read, in_axes=(0, 0, None, 0))(params, keys, j, s)
        # the reading's inputs and maps in buffers of their own: XLA:CPU fuses a gather into its
        # consumers and redoes it at every read (the Sobel reads each Ω nine times), and a loop
        # fusion with a gather inside runs as scalar code (docs/performance.md)
        x = dataclasses.replace(x, log_post_nearest=_materialize(x.log_post_nearest, j >= 0))
        maps = _materialize(jax.vmap(read)(params, x), j >= 0)
        # S and log P(I|O) apart from the log densities: the Sobel's shifted reads and the
        # table's dynamic slice in one loop fusion with them ran as scalar code
        S, LI = _materialize(jax.vmap(saliency_and_inhibition)(LI_tables, s, maps), j >= 0)
        s = jax.vmap(score_and_pick, in_axes=(0, 0, None, 0, 0, 0, 0, 0))(params, keys, j, s, active, maps, S, LI)
        return s, ((v, ec, active) if trace else None)

    (l, gamma, n_cov, ys), s = _run_steps(step, init, H, trace, return_state=True)
    if trace:  # (horizon, B, …) → (B, horizon, …)
        ys = jax.tree_util.tree_map(lambda q: jnp.moveaxis(q, 0, 1), ys)
    res = _finish(scenario, l, gamma, n_cov, ys, params, trace)
    return dataclasses.replace(res, n_full=s.bad.astype(jnp.int32)[:, None])
