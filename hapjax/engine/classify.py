"""The confusion study's compiled kernels: sense n samples of a true material with the SPEC's
noise, classify them with the clean model (π_per, MAP, ties to the lowest index) after each
sample, and the chunk driver's per-trial keys (see `hapjax.studies.confusion` for the key rule).
"""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp
from jax import lax

from hapjax.engine.rng import (
    bits_to_normal,
    is_threefry,
    raw_key_data,
    threefry2x32,
    trial_bits,
)
from hapjax.model.materials import MaterialTable

# ============================================================================ the classifier

def _lookup(idx: jax.Array, values: jax.Array) -> jax.Array:
    """values[idx] for a small static table, as selects (they vectorise; a gather does not)."""
    out = jnp.zeros(idx.shape, values.dtype)
    for k in range(values.shape[0]):
        out = jnp.where(idx == k, values[k], out)
    return out


def _argmax_rows(acc: jax.Array) -> jax.Array:
    """argmax over axis 0 of (N, B), ties → lowest index (strict > in index order).

    Written as N-1 compare/selects on (B,) rows: on XLA CPU this fuses into the likelihood
    loop, where `jnp.argmax`'s variadic reduce ran ~2.5× slower when this was measured.
    """
    best = acc[0]
    idx = jnp.zeros(acc.shape[1:], jnp.int32)
    for n in range(1, acc.shape[0]):
        better = acc[n] > best
        best = jnp.where(better, acc[n], best)
        idx = jnp.where(better, jnp.int32(n), idx)
    return idx


def _decisions(table: MaterialTable, materials: jax.Array, noise: jax.Array, z: jax.Array) -> jax.Array:
    """MAP decisions after 1..K samples from standard normals z (K, 2, B).

    The per-sample log-likelihood drops the constant -½·log 2π of both features, which does
    not change the argmax; `lax.scan` over samples keeps one compiled step for every K, so the
    arithmetic of the first k decisions is the same whatever K is.

    Returns:
      (K, B) int32.
    """
    muE_m = _lookup(materials, table.mu_E)
    muC_m = _lookup(materials, table.mu_C)
    sE_m = jnp.sqrt(_lookup(materials, table.sigma_E) ** 2 + (noise * muE_m) ** 2)
    sC_m = jnp.sqrt(_lookup(materials, table.sigma_C) ** 2 + (noise * muC_m) ** 2)
    e = muE_m + sE_m * z[:, 0]  # (K, B) sensed texture e'
    c = muC_m + sC_m * z[:, 1]  # (K, B) sensed compliance c'
    inv_E = (1.0 / table.sigma_E)[:, None]  # (N, 1) constants of the clean model
    inv_C = (1.0 / table.sigma_C)[:, None]
    log_norm = -(jnp.log(table.sigma_E) + jnp.log(table.sigma_C))[:, None]
    mu_E = table.mu_E[:, None]
    mu_C = table.mu_C[:, None]

    def step(acc, ec):
        ej, cj = ec
        wE = (ej[None, :] - mu_E) * inv_E
        wC = (cj[None, :] - mu_C) * inv_C
        acc = acc + (-0.5 * (wE * wE + wC * wC) + log_norm)  # (N, B) Σ_j log P(e_j|M)P(c_j|M)
        return acc, _argmax_rows(acc)

    acc0 = jnp.zeros((table.mu_E.shape[0], materials.shape[0]), jnp.float32)
    _, d = lax.scan(step, acc0, (e, c))
    return d


# The classifier runs as a pipeline of separately jitted kernels. Compiled as one program,
# XLA CPU fuses the threefry hash into each of the fusions that erf_inv is split into (and, in
# the study driver, the trial-key hash into every normal), recomputing it there; and it drops
# `lax.optimization_barrier` on CPU. Kernel boundaries materialise the intermediates: 1.3–1.7×
# faster in interleaved A/B timings on the 2-core CPU. Traced inside a caller's jit, the
# kernels inline into one program with the same results.

@partial(jax.jit, static_argnames="n_samples")
def _bits_kernel(key_data: jax.Array, n_samples: int) -> jax.Array:
    return trial_bits(key_data[:, 0], key_data[:, 1], n_samples)


@jax.jit
def _normal_kernel(bits: jax.Array) -> jax.Array:
    return bits_to_normal(bits)


@jax.jit
def _decide_kernel(table: MaterialTable, materials: jax.Array, noise: jax.Array, z: jax.Array) -> jax.Array:
    materials = jnp.asarray(materials, jnp.int32)
    noise = jnp.broadcast_to(jnp.asarray(noise, jnp.float32), materials.shape)
    return _decisions(table, materials, noise, z).T


@partial(jax.jit, static_argnames="n_samples")
def _generic_normals(keys: jax.Array, n_samples: int) -> jax.Array:
    return jnp.transpose(jax.vmap(lambda k: jax.random.normal(k, (n_samples, 2), jnp.float32))(keys), (1, 2, 0))


def classify_batch(table: MaterialTable, materials: jax.Array, noise: jax.Array, keys: jax.Array,
                   n_samples: int) -> jax.Array:
    """MAP decisions of B independent confusion trials after 1..n_samples samples each.

    Equal, trial by trial, to drawing ``z = jax.random.normal(keys[b], (n_samples, 2))``,
    sensing ``e'_j = μ_E(m) + sqrt(σ_E(m)² + λ²μ_E(m)²)·z[j, 0]`` (likewise c' with z[j, 1],
    as `hapjax.model.perception.sense`) and taking the argmax of the cumulative clean log-likelihood
    (eq:objectiveHapticStimulus, eq:categorizationHapticStimulus). Pure; runs as three jitted
    kernels (see above), and may itself be traced by jit or vmap.

    Args:
      table: the material model, arrays (N,).
      materials: (B,) int32 true material index of each trial, 0 … N-1 (not checked under jit).
      noise: (B,) float32 λ of each trial (or a scalar).
      keys: (B,) typed PRNG keys (or (B, 2) uint32 raw threefry keys), one per trial.
      n_samples: samples per trial (static; one compile per value).

    Returns:
      (B, n_samples) int32: column k-1 is the decision after k samples.
    """
    if is_threefry(keys):
        z = _normal_kernel(_bits_kernel(raw_key_data(keys), n_samples))
    else:  # another PRNG implementation: the generic (slow) path, same definition of the stream
        z = _generic_normals(keys, n_samples)
    return _decide_kernel(table, materials, noise, z)


# ============================================================================ chunked driver

def _divmod(i: jax.Array, d: jax.Array) -> tuple[jax.Array, jax.Array]:
    """(i // d, i % d) for int32 i ≥ 0 and a traced d ≥ 1, exact where i // d < 2^20.

    x86 has no vector integer division, so XLA scalarises `//` by a traced divisor; a float32
    quotient corrected by one step is exact here (its error is below one for such quotients)
    and vectorises.
    """
    q = (i.astype(jnp.float32) * (1.0 / d.astype(jnp.float32))).astype(jnp.int32)
    r = i - q * d
    q = jnp.where(r < 0, q - 1, jnp.where(r >= d, q + 1, q))
    return q, i - q * d


@partial(jax.jit, static_argnames=("n", "chunk"))
def _trial_keys_kernel(seed_data: jax.Array, setting: jax.Array, start: jax.Array, trials: jax.Array,
                       *, n: int, chunk: int):
    """Material index and trial key words of the flat trials start … start+chunk-1.

    Flat trial i is trial i mod `trials` of material i // `trials` (material-major); indices
    past the end (the last chunk's padding) are clamped and must be dropped by the caller.

    Returns:
      m (chunk,) int32 and the (chunk, 2) uint32 key data of
      fold_in(fold_in(fold_in(key(seed), setting), m), t).
    """
    i = start + jnp.arange(chunk, dtype=jnp.int32)
    m, t = _divmod(i, trials)
    m = jnp.clip(m, 0, n - 1)
    zero = jnp.uint32(0)
    s1, s2 = threefry2x32(seed_data[0], seed_data[1], zero, setting.astype(jnp.uint32))  # setting key
    m1, m2 = threefry2x32(s1, s2, zero, jnp.arange(n, dtype=jnp.uint32))                # (N,) material keys
    k1, k2 = _lookup(m, m1), _lookup(m, m2)
    t1, t2 = threefry2x32(k1, k2, jnp.zeros_like(k1), t.astype(jnp.uint32))             # (chunk,) trial keys
    return m, jnp.stack([t1, t2], axis=1)


@partial(jax.jit, static_argnames="take")
def _cells_kernel(table: MaterialTable, m: jax.Array, noise: jax.Array, z: jax.Array, *, take: tuple):
    """Confusion cells m·N + decision, (len(take), chunk) int32: row r after take[r] + 1 samples."""
    n = table.mu_E.shape[0]
    d = _decisions(table, m, jnp.broadcast_to(noise, m.shape), z)
    return m[None, :] * n + d[jnp.asarray(take)]


def _chunk_cells(table, seed_data, setting, noise, start, trials, *, n_samples: int, take: tuple,
                 chunk: int):
    m, kd = _trial_keys_kernel(seed_data, setting, start, trials, n=table.n, chunk=chunk)
    z = _normal_kernel(_bits_kernel(kd, n_samples))
    return _cells_kernel(table, m, noise, z, take=take)



