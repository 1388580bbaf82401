"""Counter-based random numbers: hapjax's unrolled threefry, bit for bit JAX's partitionable
threefry (`jax.random.fold_in`, `jax.random.normal`).

JAX lowers threefry on CPU to a rolled while loop, several times slower than this unrolled hash;
the confusion study and the exploration kernels draw their normals here (tested bit for bit
against `jax.random`). Partitionable threefry hashes the flat element index as its counter, so
the first k rows of a trial's normals do not depend on how many are drawn (the prefix property).
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

_UINT32 = np.uint32



# ============================================================================ random numbers

_ROTATIONS = ((13, 15, 26, 6), (17, 29, 16, 24))


def _rotl(x: jax.Array, d: int) -> jax.Array:
    return lax.shift_left(x, _UINT32(d)) | lax.shift_right_logical(x, _UINT32(32 - d))


def threefry2x32(k1, k2, x1, x2):
    """Threefry-2x32 (20 rounds), bit-identical to JAX's `threefry2x32_p`, with constant shifts.

    Args:
      k1, k2: uint32 key words, broadcastable against x1, x2.
      x1, x2: uint32 counter words.

    Returns:
      (y1, y2) uint32, the broadcast shape.
    """
    ks = (k1, k2, k1 ^ k2 ^ _UINT32(0x1BD11BDA))
    x1 = x1 + ks[0]
    x2 = x2 + ks[1]
    for i in range(5):  # static unroll: the point of this function (see the module docstring)
        for r in _ROTATIONS[i % 2]:
            x1 = x1 + x2
            x2 = x1 ^ _rotl(x2, r)
        x1 = x1 + ks[(i + 1) % 3]
        x2 = x2 + ks[(i + 2) % 3] + _UINT32(i + 1)
    return x1, x2


def fold_in_data(key_data: jax.Array, data: jax.Array) -> jax.Array:
    """`jax.random.fold_in` on raw threefry key data, broadcast over leading axes.

    Args:
      key_data: (..., 2) uint32 threefry key words.
      data: integer array broadcastable to key_data[..., 0].

    Returns:
      (..., 2) uint32 key words, equal to key_data(fold_in(key, data)) element-wise.
    """
    d = jnp.asarray(data).astype(jnp.uint32)
    y1, y2 = threefry2x32(key_data[..., 0], key_data[..., 1], jnp.zeros_like(d), d)
    return jnp.stack([y1, y2], axis=-1)


def bits_to_normal(bits: jax.Array) -> jax.Array:
    """uint32 bits → float32 N(0, 1), exactly as `jax.random.normal` transforms them."""
    lo = np.nextafter(np.float32(-1.0), np.float32(0.0))
    f = lax.bitcast_convert_type(lax.shift_right_logical(bits, _UINT32(9)) | _UINT32(0x3F800000),
                                 jnp.float32) - np.float32(1.0)
    u = lax.max(lo, f * (np.float32(1.0) - lo) + lo)
    return np.float32(math.sqrt(2.0)) * lax.erf_inv(u)


def trial_bits(k1: jax.Array, k2: jax.Array, n_samples: int) -> jax.Array:
    """Random bits of B trials: (n_samples, 2, B) uint32, the bits behind `trial_normals`."""
    counter = jnp.arange(2 * n_samples, dtype=jnp.uint32).reshape(n_samples, 2, 1)
    y1, y2 = threefry2x32(k1[None, None, :], k2[None, None, :], jnp.zeros_like(counter), counter)
    return y1 ^ y2  # partitionable threefry: one hash of counter (0, flat index) per 32-bit word


def trial_normals(key_data: jax.Array, n_samples: int) -> jax.Array:
    """Standard normals of B trials, sample-major: z[j, f, b] = normal(key_b, (n_samples, 2))[j, f].

    Args:
      key_data: (B, 2) uint32 threefry trial keys.
      n_samples: samples per trial (static).

    Returns:
      (n_samples, 2, B) float32; f = 0 texture E, f = 1 compliance C.
    """
    return bits_to_normal(trial_bits(key_data[:, 0], key_data[:, 1], n_samples))


def is_threefry(keys: jax.Array) -> bool:
    if jnp.issubdtype(keys.dtype, jax.dtypes.prng_key):
        return str(jax.random.key_impl(keys)) == "threefry2x32"
    return keys.dtype == jnp.uint32 and keys.ndim == 2 and keys.shape[-1] == 2


def raw_key_data(keys: jax.Array) -> jax.Array:
    """The (..., 2) uint32 words of threefry keys, typed (`jax.random.key`) or raw already."""
    if jnp.issubdtype(keys.dtype, jax.dtypes.prng_key):
        return jax.random.key_data(keys)
    return keys




