"""The generic kernel: one trial under any reading and any policy, argmax over the whole grid.

Per touch it updates what the touch changed — the touched voxel's posterior, Ω and U, its first
visit and place on the path, the nearest-visited bookkeeping by a strict-distance test against
one precomputed offset table (as `incremental.trial`) — then calls the reading
(`hapjax.model.readings`) for the maps, scores them and lets the policy (`hapjax.model.policies`)
pick the next touch. The K nearest visited voxels are kept (`insert_nearest`) only for readings
that read them (`readings.kept_nearest`). A batch's trials run through a pool of slots
(`pool.run_pool`). With `nearest` or `prior` and `pi_tar` it gives the window kernel's trials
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
    _touch_common,
    _window_at,
    flat_index,
    log_inhibition_table,
    offsets_sq,
    unflatten,
)
from hapjax.engine.kernels.pool import SLOTS, param_table, put, run_pool
from hapjax.model import perception as per
from hapjax.model import target as tar
from hapjax.model.config import ExploreConfig
from hapjax.model.materials import MaterialTable
from hapjax.model.params import ExploreParams
from hapjax.model.policies import get_policy, pick, policy_saliency
from hapjax.model.readings import BIG, K_NEAREST, ReadingInputs, as_maps, get_reading, kept_nearest
from hapjax.model.scenarios import Scenario


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class GenericState:
    """The carry of one trial: the evidence, each voxel's own maps, the path, the stop rule."""

    loglik: jax.Array       # (V, N) accumulated log-likelihoods
    log_post: jax.Array     # (V, N) normalised log posteriors (uniform while unvisited)
    post: jax.Array         # (N, V) the posteriors as probabilities, material first
    omega: jax.Array        # (V,) own Ω
    U: jax.Array            # (V,) own U
    first_visit: jax.Array  # (V,) int32
    owner: jax.Array        # (V,) nearest visited voxel (−1 before the first touch)
    mindist: jax.Array      # (V,) its squared distance
    knear: jax.Array        # (K, V) the K nearest visited voxels (K = 0 unless the reading reads them)
    kd2: jax.Array          # (K, V) their squared distances
    path: jax.Array         # (H,) distinct visited voxels in first-visit order, −1 beyond
    n_visited: jax.Array
    covered: jax.Array      # (X+2, Y+2, Z+2) benchmark voxels covered, padded grid
    n_cov: jax.Array
    l: jax.Array
    gamma: jax.Array
    done: jax.Array
    target: jax.Array
    bad: jax.Array          # a touch's reading gave a non-finite map


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class Slots:
    """The pool's slots (`pool.run_pool`): each one's trial state, parameters, key and log P(I|O)
    table, with a leading (B,) axis."""

    s: GenericState
    p: jax.Array            # (B, P) the parameters' leaves, as float32
    key: jax.Array
    LI: jax.Array

    @property
    def done(self):
        return self.s.done


def insert_nearest(knear, kd2, v, d2, new_visit):
    """The K nearest visited voxels (K, V) after voxel v, at squared distances d2 (V,), is visited
    (when `new_visit`): v goes after every entry no farther, so ties stay in visit order."""
    K = knear.shape[0]
    if K == 0:
        return knear, kd2
    pos = jnp.sum((kd2 <= d2[None, :]).astype(jnp.int32), axis=0)       # (V,) v's rank
    rows_n, rows_d = [], []
    for k in range(K):
        prev_n = knear[k - 1] if k else jnp.full_like(knear[0], -1)
        prev_d = kd2[k - 1] if k else jnp.full_like(kd2[0], jnp.inf)
        rows_n.append(jnp.where(k < pos, knear[k], jnp.where(k == pos, v, prev_n)))
        rows_d.append(jnp.where(k < pos, kd2[k], jnp.where(k == pos, d2, prev_d)))
    return (jnp.where(new_visit, jnp.stack(rows_n), knear), jnp.where(new_visit, jnp.stack(rows_d), kd2))


def _k_inputs(a, K, fill):
    """A kept (K, V) table, or, where the reading does not read it (K = 0), a constant stand-in."""
    return a if a.shape[0] == K else jnp.full((K,) + a.shape[1:], fill, a.dtype)


def trials_generic(table: MaterialTable, scenario: Scenario, params: ExploreParams, keys: jax.Array,
                   config: ExploreConfig = ExploreConfig(), trace: bool = False, slots: int | None = None
                   ) -> TrialResult:
    """A batch of trials (SPEC "Exploration trial") under `config.reading` and `config.policy`.

    The n trials run through `slots` slots (`pool.run_pool`): a slot whose trial stopped takes
    the next one, so no slot steps a stopped trial for long. Each touch is
    three per-trial stages, vmapped, with the slots in between: `touch_and_read` (sense, the
    touched voxel's update, the reading's inputs), `read` (the reading's maps) and
    `score_and_pick` (S, the log densities, the policy). Inputs and maps cross between them
    through `_materialize`, whose predicate (the pool's step count) is unbatched at that level;
    under a vmap of the whole trial it would be batched, the conditional a select, and XLA
    would fuse the gathers into their consumers.

    Args:
      params: ExploreParams with leaves of shape (n,); keys: (n,) trial keys.
      slots: trials stepped at once (default `pool.SLOTS`); memory follows it, the results do
        not depend on it.

    Returns:
      TrialResult with a leading trial axis (n,); `bad` (n,) is True where a reading's map was
      not finite, or the policy picked an index outside the grid, at some touch (`simulate`
      reports it).
    """
    shape = scenario.shape
    V, N, H, n = scenario.materials.size, table.n, config.horizon, keys.shape[0]
    B = min(SLOTS if slots is None else max(1, int(slots)), n)
    a, b = scenario.task[0], scenario.task[1]
    reading = get_reading(config.reading)
    K = kept_nearest(config.reading)
    get_policy(config.policy)                 # a bad name fails before tracing the trial
    d2_table = offsets_sq(shape)
    coords = unflatten(jnp.arange(V, dtype=jnp.int32), shape)
    bench = scenario.benchmark.reshape(-1)

    def one(x):
        return jnp.broadcast_to(x, (B,) + jnp.shape(x))

    start = GenericState(
        loglik=jnp.zeros((V, N), jnp.float32), log_post=jnp.full((V, N), -jnp.log(jnp.float32(N))),
        post=jnp.exp(jnp.full((N, V), -jnp.log(jnp.float32(N)))),
        omega=jnp.full((V,), 0.5, jnp.float32), U=jnp.ones((V,), jnp.float32),
        first_visit=jnp.full((V,), BIG, jnp.int32), owner=jnp.full((V,), -1, jnp.int32),
        mindist=jnp.full((V,), jnp.inf, jnp.float32), knear=jnp.full((K, V), -1, jnp.int32),
        kd2=jnp.full((K, V), jnp.inf, jnp.float32), path=jnp.full((H,), -1, jnp.int32), n_visited=jnp.int32(0),
        covered=jnp.zeros(tuple(s + 2 for s in shape), bool), n_cov=jnp.int32(0), l=jnp.int32(0), gamma=jnp.float32(0.0), done=jnp.bool_(False),
        target=flat_index(scenario.start, shape).astype(jnp.int32), bad=jnp.bool_(False))
    ptab, params_of = param_table(params)
    # every slot starts empty (done): the first refill loads it, tables and all
    init = Slots(s=jax.tree_util.tree_map(one, dataclasses.replace(start, done=jnp.bool_(True))),
                 p=one(jnp.zeros(ptab.shape[1:], jnp.float32)), key=one(keys[0]),
                 LI=jnp.zeros((B,) + tuple(2 * d - 1 for d in shape), jnp.float32))

    def load(sl: Slots, tid, mask):
        """Slots where `mask` start trial `tid`: its key, its parameters, log P(I|O) and a fresh state."""
        p = put(mask, ptab[tid], sl.p)
        LI = jax.lax.cond(jnp.any(mask),
                          lambda: put(mask, jax.vmap(lambda q: log_inhibition_table(q, shape))(params_of(p)), sl.LI),
                          lambda: sl.LI)
        s = jax.tree_util.tree_map(lambda q, o: put(mask, jnp.broadcast_to(q, o.shape), o), start, sl.s)
        return Slots(s=s, p=p, key=put(mask, keys[tid], sl.key), LI=LI)

    def result(sl: Slots):
        return {"l": sl.s.l, "gamma": sl.s.gamma, "n_cov": sl.s.n_cov, "bad": sl.s.bad}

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
        knear, kd2 = insert_nearest(s.knear, s.kd2, v, d2, new_visit)
        s = GenericState(
            loglik=s.loglik.at[v].set(row), log_post=s.log_post.at[v].set(lp), post=s.post.at[:, v].set(jnp.exp(lp)),
            omega=s.omega.at[v].set(tar.omega(lp, a, b)), U=s.U.at[v].set(tar.uncertainty(lp)),
            first_visit=s.first_visit.at[v].min(j), owner=jnp.where(closer, v, s.owner),
            mindist=jnp.where(closer, d2, s.mindist), knear=knear, kd2=kd2, path=s.path.at[k].set(jnp.where(new_visit, v, s.path[k])),
            n_visited=s.n_visited + new_visit.astype(jnp.int32), covered=covered, n_cov=n_cov, l=l,
            gamma=gamma, done=done, target=v, bad=s.bad)
        near = jnp.maximum(s.owner, 0)
        x = ReadingInputs(log_post=s.log_post, omega=s.omega, U=s.U, visited=s.first_visit < BIG,
                          first_visit=s.first_visit, nearest=near, d2_nearest=s.mindist,
                          log_post_nearest=s.log_post[near], post_nearest=s.post[:, near],
                          knearest=_k_inputs(s.knear, K_NEAREST, -1), d2_knearest=_k_inputs(s.kd2, K_NEAREST, jnp.inf),
                          path=s.path,
                          n_visited=s.n_visited, last=v, coords=coords,
                          task=jnp.stack([a, b]).astype(jnp.int32), shape=shape)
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

    def score_and_pick(p, key, j, s: GenericState, active, x: ReadingInputs, maps, S, LI):
        """One trial: the log densities and the policy's pick."""
        omega_map, U_map, _ = maps
        nxt, ok = pick(p, config, shape, LI, omega_map, U_map, S, x, s.covered, bench, key, j)
        return dataclasses.replace(s, target=nxt, bad=s.bad | (active & ~ok))

    def step(sl: Slots, j, i):
        v = sl.s.target
        p = params_of(sl.p)
        s, ec, active, x = jax.vmap(touch_and_read)(p, sl.key, j, sl.s)
        # the reading's inputs and maps in buffers of their own: XLA:CPU fuses a gather into its
        # consumers and redoes it at every read (the Sobel reads each Ω nine times), and a loop
        # fusion with a gather inside runs as scalar code (docs/performance.md)
        x = dataclasses.replace(x, log_post_nearest=_materialize(x.log_post_nearest, i >= 0),
                                post_nearest=_materialize(x.post_nearest, i >= 0))
        maps = _materialize(jax.vmap(read)(p, x), i >= 0)
        # S and log P(I|O) apart from the log densities: the Sobel's shifted reads and the
        # table's dynamic slice in one loop fusion with them ran as scalar code
        S, LI = _materialize(jax.vmap(saliency_and_inhibition)(sl.LI, s, maps), i >= 0)
        s = jax.vmap(score_and_pick)(p, sl.key, j, s, active, x, maps, S, LI)
        return dataclasses.replace(sl, s=s), ((v, ec, active) if trace else None)

    out, ys = run_pool(step, load, result, init, n, B, H, trace)
    res = _finish(scenario, out["l"], out["gamma"], out["n_cov"], ys, params, trace)
    return dataclasses.replace(res, bad=out["bad"])
