"""The confusion study of π_per: paper Table I and the noise-level bar figure (Sec. IV-A, V-A).

A *trial* of true material m draws n_samples sensed samples (e'_j, c'_j) with the SPEC's noise
(e' ~ N(μ_E(m), sqrt(σ_E(m)² + λ²μ_E(m)²)), likewise for C), classifies them with the clean
model and records the MAP decision after 1, 2, …, n_samples samples (ties → lowest index).

Random numbers (the key convention; `hapjax sweep --study confusion` folds in the same way):

* trial t of material m in setting s uses the key
  ``fold_in(fold_in(fold_in(jax.random.key(seed), s), m), t)``; in `confusion_counts` the
  setting s of a noise level is its position in `noises` (0 for a single level);
* the normals of one trial are ``jax.random.normal(trial_key, (n_samples, 2))`` under JAX's
  default ``jax_threefry_partitionable=True`` (row j = sample j, columns E, C). Partitionable
  threefry hashes the flat element index as its counter, so the first k rows do not depend on
  n_samples: decisions after k samples are the same whatever n_samples is (the prefix
  property). hapjax computes this stream itself with an unrolled, bit-identical threefry
  (JAX's CPU lowering of threefry is a rolled loop, several times slower), so the stream is
  also independent of that flag;
* results never depend on the chunking: every trial's key follows from (seed, s, m, t) only.

The jitted core (`classify_batch` and the kernels of the chunk driver) does no IO; statistics
(Wilson intervals, total-variation distances) and the paper's CSV layout are plain NumPy below.
"""

from __future__ import annotations

import csv
import io
import math
import sys
from functools import partial
from importlib import resources
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from hapjax.errors import HapjaxError
from hapjax.materials import MaterialTable

#: Two-sided 95 % normal quantile, for the Wilson intervals.
Z95 = 1.959963984540054
#: The paper's Table I, by number of samples (k + 1): rows true, columns perceived, 400 a row.
PAPER_FILES = {1: "confusion_k0.csv", 5: "confusion_k4.csv"}
#: Header cell of the paper's layout.
CORNER = "true\\perceived"
#: Trials per chunk of `confusion_counts`. On the 2-core CPU 2^15 … 2^16 were fastest
#: (bench/bench_perception.py, --chunk); memory grows linearly with it (~3 MB per 2^14 trials at K=5).
DEFAULT_CHUNK = 1 << 16
#: Upper bound on trials per material (flat trial indices must fit in int32).
MAX_TRIALS = (1 << 31) // 64

_UINT32 = np.uint32


# ============================================================================ random numbers

_ROTATIONS = ((13, 15, 26, 6), (17, 29, 16, 24))


def _rotl(x: jax.Array, d: int) -> jax.Array:
    return lax.shift_left(x, _UINT32(d)) | lax.shift_right_logical(x, _UINT32(32 - d))


def _threefry2x32(k1, k2, x1, x2):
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
    y1, y2 = _threefry2x32(key_data[..., 0], key_data[..., 1], jnp.zeros_like(d), d)
    return jnp.stack([y1, y2], axis=-1)


def _bits_to_normal(bits: jax.Array) -> jax.Array:
    """uint32 bits → float32 N(0, 1), exactly as `jax.random.normal` transforms them."""
    lo = np.nextafter(np.float32(-1.0), np.float32(0.0))
    f = lax.bitcast_convert_type(lax.shift_right_logical(bits, _UINT32(9)) | _UINT32(0x3F800000),
                                 jnp.float32) - np.float32(1.0)
    u = lax.max(lo, f * (np.float32(1.0) - lo) + lo)
    return np.float32(math.sqrt(2.0)) * lax.erf_inv(u)


def _trial_bits(k1: jax.Array, k2: jax.Array, n_samples: int) -> jax.Array:
    """Random bits of B trials: (n_samples, 2, B) uint32, the bits behind `trial_normals`."""
    counter = jnp.arange(2 * n_samples, dtype=jnp.uint32).reshape(n_samples, 2, 1)
    y1, y2 = _threefry2x32(k1[None, None, :], k2[None, None, :], jnp.zeros_like(counter), counter)
    return y1 ^ y2  # partitionable threefry: one hash of counter (0, flat index) per 32-bit word


def trial_normals(key_data: jax.Array, n_samples: int) -> jax.Array:
    """Standard normals of B trials, sample-major: z[j, f, b] = normal(key_b, (n_samples, 2))[j, f].

    Args:
      key_data: (B, 2) uint32 threefry trial keys.
      n_samples: samples per trial (static).

    Returns:
      (n_samples, 2, B) float32; f = 0 texture E, f = 1 compliance C.
    """
    return _bits_to_normal(_trial_bits(key_data[:, 0], key_data[:, 1], n_samples))


def _is_threefry(keys: jax.Array) -> bool:
    if jnp.issubdtype(keys.dtype, jax.dtypes.prng_key):
        return str(jax.random.key_impl(keys)) == "threefry2x32"
    return keys.dtype == jnp.uint32 and keys.ndim == 2 and keys.shape[-1] == 2


def raw_key_data(keys: jax.Array) -> jax.Array:
    """The (..., 2) uint32 words of threefry keys, typed (`jax.random.key`) or raw already."""
    if jnp.issubdtype(keys.dtype, jax.dtypes.prng_key):
        return jax.random.key_data(keys)
    return keys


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
    return _trial_bits(key_data[:, 0], key_data[:, 1], n_samples)


@jax.jit
def _normal_kernel(bits: jax.Array) -> jax.Array:
    return _bits_to_normal(bits)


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
    as `hapjax.perception.sense`) and taking the argmax of the cumulative clean log-likelihood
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
    if _is_threefry(keys):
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
    s1, s2 = _threefry2x32(seed_data[0], seed_data[1], zero, setting.astype(jnp.uint32))  # setting key
    m1, m2 = _threefry2x32(s1, s2, zero, jnp.arange(n, dtype=jnp.uint32))                # (N,) material keys
    k1, k2 = _lookup(m, m1), _lookup(m, m2)
    t1, t2 = _threefry2x32(k1, k2, jnp.zeros_like(k1), t.astype(jnp.uint32))             # (chunk,) trial keys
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


def _as_int(x, name: str, low: int, high: int | None = None) -> int:
    if isinstance(x, bool) or not isinstance(x, (int, np.integer)):
        try:
            f = float(x)
        except (TypeError, ValueError):
            raise HapjaxError(f"{name}={x!r} is not an integer") from None
        if not f.is_integer():
            raise HapjaxError(f"{name}={x!r} is not an integer")
        x = int(f)
    x = int(x)
    if x < low:
        raise HapjaxError(f"{name}={x} must be >= {low}")
    if high is not None and x > high:
        raise HapjaxError(f"{name}={x} must be <= {high}")
    return x


def validate_study(trials, samples, noises, seed, chunk) -> tuple[int, tuple, tuple, int, int]:
    """Check the settings of a confusion study; returns them normalised.

    Raises:
      HapjaxError naming the field and the value.
    """
    trials = _as_int(trials, "trials", 1, MAX_TRIALS)
    samples = tuple(samples) if np.ndim(samples) else (samples,)
    if not samples:
        raise HapjaxError("samples: at least one sample count is needed")
    samples = tuple(_as_int(s, "samples", 1, 1000) for s in samples)
    if len(set(samples)) != len(samples):
        raise HapjaxError(f"samples={','.join(map(str, samples))}: duplicate sample count")
    noises = tuple(noises) if np.ndim(noises) else (noises,)
    if not noises:
        raise HapjaxError("noise: at least one noise level is needed")
    out = []
    for lam in noises:
        try:
            f = float(lam)
        except (TypeError, ValueError):
            raise HapjaxError(f"noise={lam!r} is not a number") from None
        if not math.isfinite(f) or f < 0:
            raise HapjaxError(f"noise={lam!r} must be a finite number >= 0 (λ, a std as a fraction of μ)")
        out.append(f)
    seed = _as_int(seed, "seed", 0, 2**32 - 1)
    chunk = _as_int(chunk, "chunk", 1, 1 << 24)
    return trials, samples, tuple(out), seed, chunk


def confusion_counts(table: MaterialTable, trials: int, samples=(1, 5), noises=(0.5,), seed: int = 0,
                     chunk: int = DEFAULT_CHUNK, progress: bool = False) -> np.ndarray:
    """Confusion tables of the perception study (paper Table I), for several λ and sample counts.

    Trials are enumerated material-major (all trials of M1, then M2, …) and classified `chunk`
    at a time, so memory follows `chunk`; one compile serves every noise level. The counts do
    not depend on `chunk` (see the module docstring for the keys).

    Args:
      table: the material model, N materials.
      trials: trials per true material (the paper: 400).
      samples: sample counts k+1 to tabulate, e.g. (1, 5) for the paper's k=0 and k=4; all
        come from the same trials (decisions after 1, …, max(samples) samples).
      noises: λ levels; level i is setting i of the key convention.
      seed: base seed.
      chunk: trials per chunk (a few jitted kernel calls each).
      progress: show a tqdm bar on stderr.

    Returns:
      (len(noises), len(samples), N, N) int64 counts, rows true, columns perceived; each row
      sums to `trials`.
    """
    trials, samples, noises, seed, chunk = validate_study(trials, samples, noises, seed, chunk)
    n = table.n
    total = n * trials
    if total + chunk >= 2**31:
        raise HapjaxError(f"trials={trials} × {n} materials is too many for one study (flat trial "
                          f"indices are int32); split it over seeds")
    # A small study runs as one chunk of the next power of two: few distinct shapes, few compiles.
    chunk = min(chunk, 1 << (total - 1).bit_length())
    n_chunks = -(-total // chunk)
    k_max = max(samples)
    take = tuple(s - 1 for s in samples)
    seed_data = jax.random.key_data(jax.random.key(seed))
    out = np.zeros((len(noises), len(samples), n, n), np.int64)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(noises) * total, unit="trial", unit_scale=True, desc="confusion",
                   leave=False, file=sys.stderr)
    try:
        for s, lam in enumerate(noises):
            acc = np.zeros((len(samples), n * n), np.int64)
            pending = None  # one chunk in flight while the host counts the previous one
            for c in range(n_chunks + 1):
                nxt = None
                if c < n_chunks:
                    nxt = (_chunk_cells(table, seed_data, jnp.uint32(s), jnp.float32(lam),
                                        jnp.int32(c * chunk), jnp.int32(trials),
                                        n_samples=k_max, take=take, chunk=chunk),
                           min(chunk, total - c * chunk))
                if pending is not None:
                    cells, valid = pending
                    cells = np.asarray(cells)[:, :valid]
                    for r in range(len(samples)):
                        # Counting on the host: XLA's CPU scatter-add measured several times slower.
                        acc[r] += np.bincount(cells[r], minlength=n * n)
                    if bar is not None:
                        bar.update(valid)
                pending = nxt
            out[s] = acc.reshape(len(samples), n, n)
    finally:
        if bar is not None:
            bar.close()
    return out


# ============================================================================ statistics

def wilson_interval(successes, n, z: float = Z95) -> tuple[np.ndarray, np.ndarray]:
    """Wilson score interval of a binomial proportion (default 95 %).

    Args:
      successes, n: arrays (broadcastable) of counts and trials (n ≥ 1).

    Returns:
      (low, high) float64 arrays in [0, 1].
    """
    x = np.asarray(successes, np.float64)
    n = np.asarray(n, np.float64)
    p = x / n
    z2 = z * z
    d = 1.0 + z2 / n
    centre = (p + z2 / (2 * n)) / d
    half = z * np.sqrt(p * (1 - p) / n + z2 / (4 * n * n)) / d
    return np.clip(centre - half, 0.0, 1.0), np.clip(centre + half, 0.0, 1.0)


def recognition(counts) -> dict:
    """Recognition rates of confusion tables with 95 % Wilson intervals.

    The average pools all trials (equal trials per row make it the mean of the per-material
    rates); its interval treats the pooled trials as binomial.

    Args:
      counts: (..., N, N) counts, rows true, columns perceived.

    Returns:
      dict of float64 arrays: ``rate``, ``low``, ``high``, ``correct``, ``trials`` of shape
      (..., N) per material, and ``average``, ``average_low``, ``average_high``,
      ``average_correct``, ``average_trials`` of shape (...).
    """
    c = np.asarray(counts, np.int64)
    correct = np.diagonal(c, axis1=-2, axis2=-1)
    rows = c.sum(-1)
    if np.any(rows <= 0):
        raise HapjaxError("confusion table has an empty row (no trials for a true material)")
    lo, hi = wilson_interval(correct, rows)
    tot_c, tot_n = correct.sum(-1), rows.sum(-1)
    alo, ahi = wilson_interval(tot_c, tot_n)
    return {"rate": correct / rows, "low": lo, "high": hi, "correct": correct, "trials": rows,
            "average": tot_c / tot_n, "average_low": alo, "average_high": ahi,
            "average_correct": tot_c, "average_trials": tot_n}


def row_freq(counts) -> np.ndarray:
    """Rows normalised to frequencies, (..., N, N) float64."""
    c = np.asarray(counts, np.float64)
    return c / c.sum(-1, keepdims=True)


def row_tv(ours, reference) -> np.ndarray:
    """Total-variation distance ½Σ_j |p_ij - q_ij| of each row (counts or frequencies).

    Returns:
      (..., N) float64 in [0, 1].
    """
    return 0.5 * np.abs(row_freq(ours) - row_freq(reference)).sum(-1)


def mean_row_tv(ours, reference) -> np.ndarray:
    """Mean over rows of `row_tv`, shape (...)."""
    return row_tv(ours, reference).mean(-1)


# ============================================================================ the paper's CSV layout

def format_confusion_csv(counts) -> str:
    """A confusion table as CSV in exactly the paper's layout: ``true\\perceived,M1..MN``.

    Args:
      counts: (N, N) non-negative integer counts, rows true, columns perceived.
    """
    c = np.asarray(counts)
    if c.ndim != 2 or c.shape[0] != c.shape[1]:
        raise HapjaxError(f"confusion table must be square (N, N), got shape {c.shape}")
    n = c.shape[0]
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow([CORNER] + [f"M{j + 1}" for j in range(n)])
    for i in range(n):
        w.writerow([f"M{i + 1}"] + [int(x) for x in c[i]])
    return buf.getvalue()


def write_confusion_csv(counts, path) -> Path:
    """Write `format_confusion_csv(counts)` to `path` (parent folders must exist)."""
    p = Path(path)
    p.write_text(format_confusion_csv(counts))
    return p


def parse_confusion_csv(text: str, source: str = "confusion table") -> np.ndarray:
    """Parse the paper's layout back to (N, N) int64 counts, checking the labels.

    Raises:
      HapjaxError naming the line, the field and the value.
    """
    rows = [r for r in csv.reader(io.StringIO(text)) if r and any(x.strip() for x in r)]
    if not rows:
        raise HapjaxError(f"{source}: empty file")
    header = [h.strip() for h in rows[0]]
    n = len(header) - 1
    want = [CORNER] + [f"M{j + 1}" for j in range(n)]
    if n < 1 or header != want:
        raise HapjaxError(f"{source}: header {','.join(header)!r} is not {','.join(want)!r}")
    if len(rows) - 1 != n:
        raise HapjaxError(f"{source}: {len(rows) - 1} rows, expected {n}")
    out = np.zeros((n, n), np.int64)
    for i, r in enumerate(rows[1:]):
        if len(r) != n + 1 or r[0].strip() != f"M{i + 1}":
            raise HapjaxError(f"{source}: line {i + 2} must be M{i + 1} followed by {n} counts, got {r!r}")
        for j, v in enumerate(r[1:]):
            try:
                x = int(v)
            except ValueError:
                raise HapjaxError(f"{source}: line {i + 2}, column M{j + 1}: {v!r} is not an integer") from None
            if x < 0:
                raise HapjaxError(f"{source}: line {i + 2}, column M{j + 1}: {x} is negative")
            out[i, j] = x
    return out


def read_confusion_csv(path) -> np.ndarray:
    """`parse_confusion_csv` of a file."""
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as e:
        raise HapjaxError(f"confusion file {str(p)!r}: cannot be read ({e.strerror})") from None
    return parse_confusion_csv(text, str(p))


def paper_confusion(samples: int) -> np.ndarray:
    """The paper's Table I after `samples` samples (1 → k=0, 5 → k=4): (10, 10) int64 counts."""
    if samples not in PAPER_FILES:
        raise HapjaxError(f"samples={samples}: the paper tabulates only {sorted(PAPER_FILES)} samples")
    name = PAPER_FILES[samples]
    text = resources.files("hapjax.data").joinpath("paper", name).read_text()
    return parse_confusion_csv(text, f"paper table {name}")


def paper_confusions() -> dict[int, np.ndarray]:
    """Both of the paper's tables, keyed by sample count: {1: (10, 10), 5: (10, 10)}."""
    return {s: paper_confusion(s) for s in PAPER_FILES}
