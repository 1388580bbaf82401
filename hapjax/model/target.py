"""π_tar: selection of the next touch target (paper Sec. V), one function per equation.

Every function is pure, jit-able and works on any X×Y×Z grid; parameters are traced arrays.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
from jax.scipy.special import betaln, xlogy

#: Each map is clipped to [EPS, 1 − EPS] before its Beta log-density (SPEC, π_tar "Target").
EPS = 1e-6
#: The clip in log space: log x and log(1 − x) each clipped to [LOG_EPS, LOG_1M_EPS] is x
#: clipped to [EPS, 1 − EPS] (rounded once, from float64, not formed from a float32 1 − EPS).
LOG_EPS = math.log(EPS)
LOG_1M_EPS = math.log1p(-EPS)
#: Ω is kept on this grid (see `omega`).
OMEGA_GRID = 2.0**20


def d_max(shape: tuple[int, int, int]) -> float:
    """Largest distance between voxel centres, ‖shape − 1‖ (SPEC, inhibition)."""
    return math.sqrt(sum((s - 1) ** 2 for s in shape))


def log_theta(alpha, beta):
    """log Θ, with Θ = 1 / max_{d∈[0,1]} d^(α−1)(1−d)^(β−1) (eq:inhibition_level_cell_v).

    The maximum sits at d* = (α−1)/(α+β−2) for α, β ≥ 1.
    """
    dstar = (alpha - 1.0) / (alpha + beta - 2.0)
    return -(xlogy(alpha - 1.0, dstar) + xlogy(beta - 1.0, 1.0 - dstar))


def inhibition(d, alpha, beta):
    """Inhibition of return I(d) = 1 − Θ d^(α−1)(1−d)^(β−1), eq:inhibition_level_cell_v.

    The paper prints the exponent as 1−β; it is read as β−1 so that I ∈ [0, 1] (SPEC).

    Args:
      d: normalised distance ‖v − ô‖ / d_max, any shape, in [0, 1].
      alpha, beta: inhibition shape parameters (paper: 1.01, 9).
    """
    # ‖v − ô‖ / d_max can round to 1 + 1 ulp at the largest distance (in float32, depending on
    # how XLA fuses the sqrt and the division), and log(1 − d) is then NaN: d ∈ [0, 1] by definition
    d = jnp.clip(d, 0.0, 1.0)
    logf = xlogy(alpha - 1.0, d) + xlogy(beta - 1.0, 1.0 - d) + log_theta(alpha, beta)
    return 1.0 - jnp.exp(logf)


def log_inhibition_terms(d2, shape, alpha, beta):
    """(log I, log(1 − I)) at squared voxel distances d2 from ô, I from eq:inhibition_level_cell_v,
    computed in log space: what P(I|O) reads (`log_beta_of_logs`), never I itself.

    1 − I = Θ f with f = d^(α−1)(1−d)^(β−1), so log(1 − I) = (α−1) log d + (β−1) log(1 − d)
    + log Θ exactly, and log I = log(1 − exp(log(1 − I))) (`log1mexp`). In float32, I itself
    keeps only a digit or two of 1 − I near I = 1 (1 − I ~ 1e-6 against an ulp of 6e-8), which
    (b − 1)·log(1 − I) with b < 1 turns into differences of 1e-3 (issue 24).

    log(1 − d) is log1p(−d) for d < 1/2, else the log of (d_max² − d2) / (d_max (d_max + √d2)),
    whose numerator is an exact integer: full relative precision up to the far corner, where it
    is exactly 0 (1 − d from a rounded d can be 1 ulp there instead, which gives
    1 − I ≈ 10^(−7(β−1)), not 0).

    Args:
      d2: squared distances ‖v − ô‖² in voxels² (exact integers in float32), any shape.
      shape: the grid (static), for d_max.
      alpha, beta: inhibition shape parameters (paper: 1.01, 9).

    Returns:
      (log I, log(1 − I)), each the shape of d2; unclipped (log I = 0 at log(1 − I) = −∞).
    """
    d2 = jnp.asarray(d2, jnp.float32)
    D2 = float(sum((s - 1) ** 2 for s in shape))
    dm = d_max(shape)
    r = jnp.sqrt(d2)
    d = r / dm
    # log(1 − d): log1p(−d) below 1/2 (d's own rounding, 1 ulp, is then all the error), else
    # the log of the exact-numerator form
    near = d < 0.5
    log_1md = jnp.where(near, jnp.log1p(-jnp.where(near, d, 0.0)),
                        jnp.log(jnp.maximum(D2 - d2, 0.0) / (dm * (dm + r))))
    log_1m = xlogy(alpha - 1.0, d) + jnp.where(beta == 1.0, 0.0, (beta - 1.0) * log_1md) + log_theta(alpha, beta)
    # log f ≤ log f_max: a rounding above it would put 1 − I above 1
    log_1m = jnp.minimum(log_1m, 0.0)
    return log1mexp(log_1m), log_1m


def log1mexp(x):
    """log(1 − exp(x)) for x ≤ 0 at full precision: log(−expm1(x)) near 0, log1p(−exp(x)) below
    −log 2 (Mächler 2012); −∞ at x = 0, 0 at x = −∞."""
    x = jnp.minimum(x, 0.0)
    near = x > -math.log(2.0)
    return jnp.where(near, jnp.log(-jnp.expm1(jnp.where(near, x, -1.0))),
                     jnp.log1p(-jnp.exp(jnp.where(near, -1.0, x))))


def uncertainty(log_post):
    """U = H(M) / max H(M) = H(M) / log N, eq:uncertainty_level_cell_v.

    Args:
      log_post: (..., N) normalised log posteriors.
    """
    p = jnp.exp(log_post)
    h = -jnp.sum(p * log_post, axis=-1)
    return h / math.log(log_post.shape[-1])


def omega(log_post, a, b):
    """Ω = (1 − (P(M=b) − P(M=a))) / 2, eq:omegaDetermination (1: surely a, 0: surely b).

    Ω is rounded to a multiple of 2^-20 (an error ≤ 4.8e-7, below the 1e-6 clip of the maps):
    every Sobel sum of such values is then exact in float32, so S — and so the argmax among
    voxels of mathematically equal saliency — is bitwise the same in every kernel and layout.

    Args:
      log_post: (..., N) normalised log posteriors.
      a, b: 0-based indices of the task materials (silicone M8 → 7, wood M10 → 9).
    """
    pa = jnp.exp(jnp.take(log_post, a, axis=-1))
    pb = jnp.exp(jnp.take(log_post, b, axis=-1))
    return jnp.round(((1.0 - (pb - pa)) * 0.5) * OMEGA_GRID) / OMEGA_GRID


def _sobel_max(x, n_spatial, taps):
    """max_i |s_i| / 16 (eq:ssDetermination) from three-tap passes over `n_spatial` axes.

    `taps(out, ax)` cuts (lo, mid, hi), the three shifted views of `out` along spatial axis ax —
    slices of that axis (`saliency_of_padded`) or strided shifts of a flat one (`saliency_of_flat`):
    the same sums in the same order either way. Axis i takes the derivative hi − lo, the others
    the smoothing (lo + 2·mid) + hi; a one-voxel-thick grid given without its z axis
    (n_spatial = 2) has s_z = 0 and the replicate-padded z smoothing (q + (q + q)) + q, the same
    operations in the same order as the 3-D path (bitwise equal).
    """
    best = None
    for axis in range(n_spatial):
        out = x
        for ax in range(n_spatial):
            lo, mid, hi = taps(out, ax)
            # additions only (mid + mid, not 2·mid): no multiply-add the compiler could contract
            # into an FMA in one fusion and not in another, so every kernel gets the same bits
            out = hi - lo if ax == axis else (lo + (mid + mid)) + hi
        if n_spatial == 2:
            out = (out + (out + out)) + out
        best = jnp.abs(out) if best is None else jnp.maximum(best, jnp.abs(out))
    return best / 16.0


def _edge_pad(x, n_spatial):
    return jnp.pad(x, [(1, 1)] * n_spatial + [(0, 0)] * (x.ndim - n_spatial), mode="edge")


def saliency(omega_map):
    """S = max(|s_x|, |s_y|, |s_z|) / 16, eq:ssDetermination.

    s_i is the 3×3×3 Sobel response of the Ω map along axis i (derivative [−1, 0, 1] along i,
    smoothing [1, 2, 1] along the other two, as scipy.ndimage.sobel), with edge-replicate padding.
    16 is the largest one-axis response for Ω ∈ [0, 1], so S ∈ [0, 1] (s_norm = 16).

    Args:
      omega_map: (X, Y, Z) float array, or (X, Y, Z, B) for a batch on the minor axis.

    Returns:
      S with the shape of omega_map.
    """
    if omega_map.shape[2] == 1:
        return saliency_of_rows(omega_map[:, :, 0])[:, :, None]
    return saliency_of_padded(_edge_pad(omega_map, 3), 3)


def saliency_of_rows(omega_map):
    """S (eq:ssDetermination) of a one-voxel-thick grid (X, Y[, B]), given without its z axis.

    The same sums as `saliency_of_padded(_edge_pad(·, 2), 2)` (bitwise equal), on the map's flat
    rows: the edge rows are replicated by one concatenation of whole rows (`pad_rows`), and the
    replicated columns by a select of the voxel itself where a shift along the row would wrap
    into the next row (`saliency_of_padded_rows`). XLA:CPU emitted the two-axis edge pad as
    concatenations in scalar code; this layout keeps every pass a vectorised slice of the minor
    axis (docs/performance.md).
    """
    X, Y = omega_map.shape[:2]
    flat = omega_map.reshape((X * Y,) + omega_map.shape[2:])
    return saliency_of_padded_rows(pad_rows(flat, Y), X, Y).reshape(omega_map.shape)


def pad_rows(flat, Y: int):
    """A one-voxel-thick grid's flat rows (X·Y, …) as `saliency_of_padded_rows` reads them: one
    spare voxel, row 0, rows 0 … X − 1, row X − 1, one spare voxel (the spare voxels are the first
    and last voxel, read only where the column select replaces them)."""
    return jnp.concatenate([flat[:1], flat[:Y], flat, flat[-Y:], flat[-1:]], axis=0)


def saliency_of_padded_rows(padded, X: int, Y: int):
    """S (X·Y, …) of an X × Y grid from its rows as `pad_rows` lays them out ((X + 2)·Y + 2, …)."""
    col = np.arange(X * Y) % Y
    first, last = jnp.asarray(col == 0), jnp.asarray(col == Y - 1)
    if padded.ndim > 1:
        first, last = (c.reshape((-1,) + (1,) * (padded.ndim - 1)) for c in (first, last))

    def taps(out, ax):
        n = out.shape[0]
        if ax == 0:     # along x: whole rows apart
            return out[: n - 2 * Y], out[Y: n - Y], out[2 * Y:]
        lo, mid, hi = out[:-2], out[1:-1], out[2:]
        return jnp.where(first, mid, lo), mid, jnp.where(last, mid, hi)

    return _sobel_max(padded, 2, taps)


def saliency_of_padded(padded, n_spatial=3):
    """S (eq:ssDetermination) of the interior of an Ω array that carries a one-voxel halo.

    The halo is the map's edge-replicate padding, or the neighbours of a block cut from the
    padded map (the windowed kernel); the result is (a−2, b−2, …) on the first `n_spatial` axes,
    trailing axes (a batch) carried along.

    Args:
      padded: the haloed array.
      n_spatial: 3, or 2 for a one-voxel-thick grid given without its z axis: with replicate
        padding s_z = 0 and the z smoothing is (p + (p + p)) + p, the same operations in the same
        order as the 3-D path (bitwise equal), on a layout whose minor axis is Y (or the batch).
    """
    def taps(out, ax):
        n = out.shape[ax]
        return tuple(jax.lax.slice_in_dim(out, k, n - 2 + k, axis=ax) for k in range(3))

    return _sobel_max(padded, n_spatial, taps)


def saliency_of_flat(flat, strides):
    """S (eq:ssDetermination) of a haloed block flattened in C order along the last axis.

    The same sums as `saliency_of_padded`, on a layout whose minor axis is the whole block (XLA
    vectorises along the minor axis only): each Sobel pass is three shifted slices of the flat
    array. Leading axes (a batch) are carried along.

    Args:
      flat: (..., L) block with a one-voxel halo on each spatial axis, flattened.
      strides: flat strides of the block's spatial axes, 2 (a one-voxel-thick grid without its
        z axis, as `saliency_of_padded(·, 2)`) or 3.

    Returns:
      (..., L − 2·Σ strides): entry k is S at the block's voxel k + Σ strides. Entries whose voxel
      lies on the halo are meaningless (the caller masks them).
    """
    def taps(out, ax):
        n, st = out.shape[-1], strides[ax]
        return out[..., : n - 2 * st], out[..., st: n - st], out[..., 2 * st:]

    return _sobel_max(flat, len(strides), taps)


def log_beta(x, a, b, log_norm=None):
    """log of the Beta(a, b) density at x clipped to [EPS, 1 − EPS].

    Used for P(U|O) = B(4, 1) and P(S|O,T) = B(3, 1) (paper Sec. V-C), whose maps float32
    holds at both ends (SPEC "Numerics"); P(I|O) = B(1, 2.5) reads I from log space instead
    (`log_inhibition_terms`). `log_norm` is betaln(a, b) when the caller has it already: a
    kernel computes it once per trial instead of at every touch (its three lgammas are dozens of
    small XLA kernels, each compiled apart, at every call site inside a loop). The same bits
    either way.
    """
    x = jnp.clip(jnp.asarray(x, jnp.float32), 0.0, 1.0)
    # log(1 − x): for x ≥ 0.5, 1 − x is exact (Sterbenz), so log it directly; below 0.5
    # log1p(−x) keeps full precision
    log1m = jnp.where(x >= 0.5, jnp.log(jnp.where(x >= 0.5, 1.0 - x, 0.5)), jnp.log1p(-jnp.minimum(x, 0.5)))
    return log_beta_of_logs(jnp.log(x), log1m, a, b, log_norm)


def log_beta_of_logs(log_x, log_1mx, a, b, log_norm=None):
    """log of the Beta(a, b) density from log x and log(1 − x), the clip to [EPS, 1 − EPS]
    applied in log space (each log clipped to [LOG_EPS, LOG_1M_EPS]).

    (a − 1)·log x + (b − 1)·log(1 − x) − log B(a, b): the density of the paper's likelihoods
    P(I|O), P(U|O), P(S|O,T) (Sec. V-C, eq:equationMain's factors). Taking the logs as inputs
    lets a map that sits within a few ulps of 0 or 1 in float32 (I near 1) be scored from the
    digits it has in log space.
    """
    lx = jnp.clip(log_x, LOG_EPS, LOG_1M_EPS)
    l1 = jnp.clip(log_1mx, LOG_EPS, LOG_1M_EPS)
    return (a - 1.0) * lx + (b - 1.0) * l1 - _norm(a, b, log_norm)


def log_beta_b1(x, a, b, log_norm=None):
    """`log_beta` where b = 1: the (b − 1)·log(1 − x) term is then exactly 0 and is skipped
    (a third of the logarithms). Bitwise equal to `log_beta` at b = 1; wrong for any other b."""
    lx = jnp.clip(jnp.log(jnp.clip(jnp.asarray(x, jnp.float32), 0.0, 1.0)), LOG_EPS, LOG_1M_EPS)
    return (a - 1.0) * lx - _norm(a, b, log_norm)


def _norm(a, b, log_norm):
    """betaln(a, b), unless the caller passed it (`log_beta`'s log_norm)."""
    return betaln(a, b) if log_norm is None else log_norm


def log_target_posterior(I, U, S, params):
    """log P(O | t, s, i, u) up to a constant: sum of the three Beta log-densities, eq:equationMain.

    P(t) is constant and dropped. `params` carries beta_I_a, beta_I_b, beta_U_a, beta_U_b,
    beta_S_a, beta_S_b. This form takes I as a float32 map (tests, plots); the kernels score
    log P(I|O) from log space instead (`engine.kernels.common.log_inhibition`, SPEC "Numerics").
    """
    return (log_beta(I, params.beta_I_a, params.beta_I_b)
            + log_beta(U, params.beta_U_a, params.beta_U_b)
            + log_beta(S, params.beta_S_a, params.beta_S_b))


def select_target(log_score, key=None):
    """ô = argmax_v of the score over the flattened grid, eq:equationMain.

    Ties go to the lowest flat C-order index (argmax semantics); with a key, uniformly at random
    among the tied maxima (the SPEC's tie-breaking variant).

    Returns:
      int32 flat index.
    """
    flat = log_score.reshape(-1)
    tied = flat == jnp.max(flat)
    if key is not None:
        r = jax.random.uniform(key, flat.shape)
        tied = tied & (r == jnp.max(jnp.where(tied, r, -1.0)))
    # first index among the maxima: two vectorisable reductions (faster than a variadic argmax
    # on CPU), identical to jnp.argmax for finite scores
    idx = jnp.arange(flat.shape[0], dtype=jnp.int32)
    return jnp.min(jnp.where(tied, idx, flat.shape[0])).astype(jnp.int32)
