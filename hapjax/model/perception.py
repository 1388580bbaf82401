"""π_per: Gaussian naive-Bayes perception of the material of one voxel (paper Sec. IV).

All functions are pure and jit-able; vmap them over trials, materials and noise levels.
Probabilities are kept in log space.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from hapjax.model.materials import MaterialTable

_LOG_2PI = 1.8378770664093453


def _log_normal(x, mu, sigma):
    z = (x - mu) / sigma
    return -0.5 * z * z - jnp.log(sigma) - 0.5 * _LOG_2PI


def log_likelihood(table: MaterialTable, e: jax.Array, c: jax.Array) -> jax.Array:
    """log P(e|M) + log P(c|M) for every material M (paper Fig. 3 b, eq:objectiveHapticStimulus numerator).

    Args:
      table: the material model, arrays of shape (N,).
      e, c: scalar texture and compliance samples.

    Returns:
      (N,) float32 log-likelihoods.
    """
    return _log_normal(e, table.mu_E, table.sigma_E) + _log_normal(c, table.mu_C, table.sigma_C)


def log_posterior(table: MaterialTable, e: jax.Array, c: jax.Array) -> jax.Array:
    """log P(M | e_0..e_k, c_0..c_k) with a uniform prior, eq:objectiveHapticStimulus.

    Args:
      e, c: (K,) samples at one voxel (K ≥ 1).

    Returns:
      (N,) normalised log posterior.
    """
    ll = jnp.sum(jax.vmap(lambda a, b: log_likelihood(table, a, b))(e, c), axis=0)
    return normalize(ll)


def normalize(log_unnorm: jax.Array) -> jax.Array:
    """Normalise an unnormalised log posterior over the last axis (uniform prior absorbed).

    log Σ exp(x) is formed as m + log1p(Σ_{i≠k} exp(x_i − m)), m = x_k the (first) maximum, not
    as m + log(Σ exp(x − m)): when one material dominates, 1 − P(M=k) = s/(1 + s) sits far below
    float32's ulp of 1, and log(1 + s) would keep only a digit of s. The entropy U of such a
    posterior is about s (eq:uncertainty_level_cell_v), so log P(U|O) = (a − 1) log U + … needs s
    to full relative precision (issue 24: a 1 % error in U ≈ 2e-6 moved a touch by 0.15 log units
    at a_U = 4).
    """
    x = jnp.asarray(log_unnorm)
    m = jnp.max(x, axis=-1, keepdims=True)
    # the other maxima (ties) count 1 each: no argmax, which XLA:CPU runs as a slow variadic reduce
    top = x == m
    s = (jnp.sum(jnp.where(top, 0.0, jnp.exp(x - m)), axis=-1, keepdims=True)
         + (jnp.sum(top, axis=-1, keepdims=True) - 1).astype(x.dtype))
    return (x - m) - jnp.log1p(s)


def map_decision(log_post: jax.Array) -> jax.Array:
    """MAP material, eq:categorizationHapticStimulus; ties go to the lowest index (argmax)."""
    return jnp.argmax(log_post, axis=-1)


def noisy_std(table: MaterialTable, noise: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Std of a sensed sample e' = e + q, e ~ N(μ, σ), q ~ N(0, λ|μ|): sqrt(σ² + (λμ)²).

    The sum of two independent Gaussians is Gaussian, so drawing e' directly from
    N(μ, sqrt(σ² + λ²μ²)) is exact in distribution and halves the random numbers needed.
    """
    sE = jnp.sqrt(table.sigma_E**2 + (noise * table.mu_E) ** 2)
    sC = jnp.sqrt(table.sigma_C**2 + (noise * table.mu_C) ** 2)
    return sE, sC


def sense(key: jax.Array, table: MaterialTable, material: jax.Array, noise: jax.Array) -> jax.Array:
    """One touch of ground-truth `material`: (e', c') with the SPEC's additive noise λ·μ.

    Returns:
      (2,) float32 array [e', c'].
    """
    return sense_from(jax.random.normal(key, (2,), jnp.float32), table, material, noise)


def sense_from(z: jax.Array, table: MaterialTable, material: jax.Array, noise: jax.Array) -> jax.Array:
    """`sense` given its two standard normal draws z (drawn ahead, e.g. for a block of touches)."""
    sE, sC = noisy_std(table, noise)
    return jnp.stack([table.mu_E[material] + sE[material] * z[0],
                      table.mu_C[material] + sC[material] * z[1]])


def classify_trial(key: jax.Array, table: MaterialTable, material: jax.Array, noise: jax.Array,
                   n_samples: int) -> jax.Array:
    """MAP decision after each of 1..n_samples samples of one trial (confusion study, Table I).

    Sample j uses key fold_in(key, j), so the first k decisions do not depend on n_samples.

    Returns:
      (n_samples,) int32: the decision after 1, 2, …, n_samples samples.
    """
    ec = jax.vmap(lambda j: sense(jax.random.fold_in(key, j), table, material, noise))(
        jnp.arange(n_samples))
    ll = jax.vmap(lambda s: log_likelihood(table, s[0], s[1]))(ec)  # (K, N)
    cum = jnp.cumsum(ll, axis=0)
    # argmax of the unnormalised cumulative log-likelihood equals the MAP of the posterior.
    return map_decision(cum).astype(jnp.int32)
