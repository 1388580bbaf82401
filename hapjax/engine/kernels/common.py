"""What every trial kernel shares: the result type, voxel indexing, log P(I|O) by distance, the
touch (sense, posterior evidence, stop-rule bookkeeping), target selection and the scan over
blocks of touches with a done mask."""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from hapjax.engine.rng import fold_in_data, raw_key_data, trial_normals
from hapjax.model import perception as per
from hapjax.model import target as tar
from hapjax.model.params import ExploreParams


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
    n_full: jax.Array | None = None    # window kernel: (levels,) touches past each window level
    bad: jax.Array | None = None       # generic kernel: a touch's reading gave a non-finite map or
                                       # the policy an index outside the grid


def flat_index(xyz, shape):
    return (xyz[..., 0] * shape[1] + xyz[..., 1]) * shape[2] + xyz[..., 2]


def unflatten(idx, shape):
    """(..., 3) voxel coordinates of flat indices; NumPy in, NumPy out (a host-side caller
    compiles nothing), else jnp."""
    z = idx % shape[2]
    y = (idx // shape[2]) % shape[1]
    x = idx // (shape[1] * shape[2])
    return (np if isinstance(idx, np.ndarray) else jnp).stack([x, y, z], axis=-1)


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

    Every kernel takes log P(I|O) from here (as tables, or at the dense kernel's distances), so
    all get the same bits. I enters in log space (`target.log_inhibition_terms`), never as a
    float32 I near 1. `log_norm`: betaln of P(I|O)'s parameters, if the caller has it
    (`target.log_beta`).
    """
    log_I, log_1mI = tar.log_inhibition_terms(d2, shape, params.alpha, params.beta)
    return tar.log_beta_of_logs(log_I, log_1mI, params.beta_I_a, params.beta_I_b, log_norm)


def log_inhibition_table(params: ExploreParams, shape):
    """log P(I|O) for every offset: (2X−1, 2Y−1, 2Z−1)."""
    return log_inhibition(params, shape, offsets_sq(shape))


def touch_normals(key, j):
    """The two standard normal draws of touch j of the trial with `key` (`perception.sense`'s):
    ``jax.random.normal(jax.random.fold_in(key, j), (2,))`` bit for bit (tested), by hapjax's
    unrolled threefry (`engine.rng`): JAX lowers threefry on CPU to a rolled loop, slower and
    dozens of XLA kernels more (docs/performance.md)."""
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


#: Touches per scan block; a batch stops after the block in which its last trial stopped (the
#: remaining steps of a scan over the full horizon would all be masked no-ops, so the result is
#: the same as one scan of `horizon` steps).
BLOCK = 8


def _run_steps(step, init, horizon, trace):
    """Run `step` for `horizon` touches in scan blocks of BLOCK, leaving early once done (the
    incremental kernel's batch, every trial stepped to the slowest; the window and generic
    kernels refill slots instead, `pool.run_pool`).

    `state` is a dataclass pytree with fields `done`, `l`, `gamma`, `n_cov` (a kernel's carry);
    `step(state, j)` gets the touch index j.

    Returns (l, gamma, n_cov, ys) with ys the per-touch outputs truncated to `horizon`.
    """
    n_blocks = -(-horizon // BLOCK)
    if trace:
        y0 = jax.eval_shape(lambda: step(init, jnp.int32(0))[1])
        bufs = jax.tree_util.tree_map(lambda a: jnp.zeros((n_blocks * BLOCK,) + a.shape, a.dtype), y0)
    else:
        bufs = None

    def body(carry):
        s, b, bufs = carry
        js = b * BLOCK + jnp.arange(BLOCK)
        s, ys = jax.lax.scan(step, s, js)
        if trace:
            bufs = jax.tree_util.tree_map(
                lambda buf, y: jax.lax.dynamic_update_slice_in_dim(buf, y, b * BLOCK, 0), bufs, ys)
        return s, b + 1, bufs

    def cond(carry):
        s, b, _ = carry
        return (b < n_blocks) & ~jnp.all(s.done)      # a batch runs until all its trials stop

    s, _, bufs = jax.lax.while_loop(cond, body, (init, jnp.int32(0), bufs))
    ys = jax.tree_util.tree_map(lambda a: a[:horizon], bufs) if trace else None
    return s.l, s.gamma, s.n_cov, ys


def _materialize(x, pred):
    """x (an array or a pytree), in buffers of its own: through a conditional, which XLA cannot fuse across.

    `pred` is true at run time (the other branch is never taken). Without it XLA:CPU fuses a
    gather into a consumer that reads each element several times (the Sobel: nine) and
    re-gathers at every read (docs/performance.md).
    """
    return jax.lax.cond(pred, lambda q: q, lambda q: jax.tree_util.tree_map(jnp.zeros_like, q), x)
