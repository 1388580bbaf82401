"""A pool of slots that runs more trials than it holds: a slot takes the next trial when its own stops.

Both the window kernel and the generic kernel run their trials through it. A batch that steps
every trial to its slowest one (as `common._run_steps` does) spends the steps after a
trial's stop on masked no-ops: under `nearest-decay` in Scenario II, half of them (l ≈ 50 of a
horizon of 100 that some trial of a batch reaches). `run_pool` runs n trials through B ≤ n
slots instead. Every BLOCK touches the slots whose trials stopped hand in their results and load
the next trials in order. A trial's touches are the same function of its key and parameters
whichever slot runs it and when (each slot is stepped with its own trial's touch index), so the
results do not depend on B, the chunk or the device count (tested).
"""

from __future__ import annotations

from collections.abc import Callable

import jax
import jax.numpy as jnp

from hapjax.engine.kernels.common import BLOCK

#: Slots per device by default: fewer keep a step's state in cache, more share a step's fixed
#: cost (the measurements behind 32: docs/performance.md).
SLOTS = 32


def param_table(params):
    """The parameters' leaves (n,) as one (n, P) float32 table, so that loading slots is one
    gather, not one per leaf; returns (table, params_of), params_of(rows (K, P)) the pytree back
    (each leaf in its own dtype; float32 holds the integer `max_touches` exactly)."""
    leaves, treedef = jax.tree_util.tree_flatten(params)
    table = jnp.stack([jnp.asarray(q, jnp.float32) for q in leaves], axis=1)
    dtypes = [q.dtype for q in leaves]

    def params_of(rows):
        return jax.tree_util.tree_unflatten(treedef, [rows[:, i].astype(d) for i, d in enumerate(dtypes)])

    return table, params_of


def put(mask, new, old):
    """`new` where `mask` (B,), else `old`: arrays with the leading (B,) axis."""
    return jnp.where(mask.reshape(mask.shape + (1,) * (old.ndim - 1)), new, old)


def first_k(todo, K):
    """The indices of the first K true entries of `todo` (B,), in order, B where there are fewer:
    one top_k (jnp.nonzero's cumulative sum and scatter are some eight XLA kernels a loop)."""
    B = todo.shape[0]
    rank, ids = jax.lax.top_k(jnp.where(todo, B - jnp.arange(B, dtype=jnp.int32), 0), K)
    return jnp.where(rank > 0, ids, B)


def k_at_a_time(todo, K, fn, carry):
    """`carry = fn(carry, ids)` for the true entries of `todo` (B,), K at a time in order (`ids`
    from `first_k`: B where fewer, which a scatter with mode="drop" ignores), until none is left;
    no step when none is true. One compiled copy of `fn` serves every batch of K."""
    def body(c):
        carry, todo = c
        ids = first_k(todo, K)
        return fn(carry, ids), todo.at[ids].set(False, mode="drop")

    return jax.lax.while_loop(lambda c: jnp.any(c[1]), body, (carry, todo))[0]


#: `k_or_all` runs the whole batch at once where more than this share of it is to do: K at a
#: time, the loop's steps cost more than the entries that needed none (at fitted parameters two
#: touches in three can reach the full grid; docs/performance.md).
ALL_AT_ONCE = 0.25


def k_or_all(todo, K, some, every, carry):
    """`every(carry)` where more than ALL_AT_ONCE of `todo` (B,) is true, else
    `k_at_a_time(todo, K, some, carry)`: the batch at once, or its true entries K at a time."""
    return jax.lax.cond(jnp.sum(todo) > ALL_AT_ONCE * todo.shape[0], every,
                        lambda c: k_at_a_time(todo, K, some, c), carry)


def run_pool(step: Callable, load: Callable, result: Callable, init, n: int, slots: int, horizon: int,
             trace: bool = False, block_start: Callable | None = None, block_inputs: Callable | None = None):
    """Run trials 0 … n−1 through `slots` slots, BLOCK touches between refills.

    Args:
      step: ``step(state, j, i) -> (state, y)``, one touch of every slot: `j` (B,) each slot's
        touch index within its trial, `i` () the pool's step count (unbatched, e.g. for
        `common._materialize`'s predicate). `y`: per slot `(v, ec, active)` with `trace`, else None.
        With `block_inputs`, ``step(state, j, i, x)``, x that touch's slice of the block's inputs.
      load: ``load(state, tid, mask) -> state``: the slots where `mask` start trial `tid` (B,)
        (clipped to n − 1 elsewhere); the others keep their state.
      result: ``result(state) -> dict`` of (B,) arrays, a slot's trial results once it is done.
      init: the slots' state, (B,) leading axes, with a boolean field `done` true in every slot.
      horizon: touches a trial can make at most (the trace's length).
      block_start: ``block_start(state) -> state``, after each refill, before the block's touches
        (every slot's touch index is then a multiple of BLOCK).
      block_inputs: ``block_inputs(state, j) -> x``, per-touch inputs of the block with a leading
        (BLOCK,) axis, computed once per block after `block_start`.

    Returns:
      (dict of (n,) results, trace (v, ec, active) with (n, horizon) leading axes or None).
    """
    B = slots
    out0 = {k: jnp.zeros((n,) + a.shape[1:], a.dtype) for k, a in jax.eval_shape(result, init).items()}

    def step_k(state, j, i, xs, k):
        if block_inputs is None:
            return step(state, j, i)
        return step(state, j, i, jax.tree_util.tree_map(lambda q: q[k], xs))

    def inputs(state, j):
        return None if block_inputs is None else block_inputs(state, j)

    if trace:
        j0 = jnp.zeros((B,), jnp.int32)
        y = jax.eval_shape(lambda s: step_k(s, j0, jnp.int32(0), inputs(s, j0), 0)[1], init)
        bufs = jax.tree_util.tree_map(lambda a: jnp.zeros((n, horizon) + a.shape[1:], a.dtype), y)
    else:
        bufs = None

    def hand_in(state, tid, out):
        fin = state.done & (tid < n)
        at = jnp.where(fin, tid, n)                 # n: dropped
        return {k: out[k].at[at].set(v, mode="drop") for k, v in result(state).items()}

    def refill(carry):
        state, tid, j, nxt, i, out, bufs = carry
        out = hand_in(state, tid, out)
        free = state.done
        new = jnp.where(free, nxt + jnp.cumsum(free.astype(jnp.int32)) - 1, tid)
        new = jnp.where(free & (new >= n), n, new)
        state = load(state, jnp.minimum(new, n - 1), free & (new < n))
        nxt = jnp.minimum(nxt + jnp.sum(free, dtype=jnp.int32), n)
        return state, new, jnp.where(free, 0, j), nxt, i, out, bufs

    def body(carry):
        state, tid, j, nxt, i, out, bufs = refill(carry)
        if block_start is not None:
            state = block_start(state)
        xs = inputs(state, j)

        def one(c, k):
            state, = c
            state, y = step_k(state, j + k, i + k, xs, k)
            return (state,), y

        (state,), ys = jax.lax.scan(one, (state,), jnp.arange(BLOCK, dtype=jnp.int32))
        if trace:   # ys: (BLOCK, B, …) at (tid, j + k); an empty slot's tid is n: dropped
            rows = jnp.broadcast_to(tid[None, :], (BLOCK, B))
            cols = j[None, :] + jnp.arange(BLOCK, dtype=jnp.int32)[:, None]
            rows = jnp.where(cols < horizon, rows, n)
            bufs = jax.tree_util.tree_map(lambda b, y: b.at[rows, cols].set(y, mode="drop"), bufs, ys)
        return state, tid, j + BLOCK, nxt, i + BLOCK, out, bufs

    def cond(carry):
        state, tid, _, nxt, _, _, _ = carry
        return (nxt < n) | jnp.any(~state.done & (tid < n))

    carry = (init, jnp.full((B,), n, jnp.int32), jnp.zeros((B,), jnp.int32), jnp.int32(0), jnp.int32(0), out0,
             bufs)
    state, tid, _, _, _, out, bufs = jax.lax.while_loop(cond, body, carry)
    return hand_in(state, tid, out), bufs
