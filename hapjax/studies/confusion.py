"""The confusion study of π_per: paper Table I and the noise-level bar figure (Sec. IV-A, V-A).

A *trial* of true material m draws n_samples sensed samples (e'_j, c'_j) with the SPEC's noise
(e' ~ N(μ_E(m), sqrt(σ_E(m)² + λ²μ_E(m)²)), likewise for C), classifies them with the clean
model and records the MAP decision after 1, 2, …, n_samples samples (ties → lowest index).

Random numbers (the key convention; `hapjax sweep --study confusion` folds in the same way):

* trial t of material m uses the key ``fold_in(fold_in(fold_in(jax.random.key(seed), r), m), t)``
  with stream r = 0 for every noise level under common random numbers (the default: a level's
  counts do not depend on which other levels are run, nor on its position), or r = the level's
  position in `noises` under ``streams='independent'`` (`hapjax.engine.rng.stream_index`);
* the normals of one trial are ``jax.random.normal(trial_key, (n_samples, 2))`` under JAX's
  default ``jax_threefry_partitionable=True`` (row j = sample j, columns E, C). Partitionable
  threefry hashes the flat element index as its counter, so the first k rows do not depend on
  n_samples: decisions after k samples are the same whatever n_samples is (the prefix
  property). hapjax computes this stream itself with an unrolled, bit-identical threefry
  (JAX's CPU lowering of threefry is a rolled loop, several times slower), so the stream is
  also independent of that flag;
* results never depend on the chunking: every trial's key follows from (seed, r, m, t) only.

The jitted core (`classify_batch` and the kernels of the chunk driver) does no IO; statistics
(Wilson intervals, total-variation distances) and the paper's CSV layout are plain NumPy below.
"""

from __future__ import annotations

import csv
import io
import math
import sys
from importlib import resources
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from hapjax.engine.classify import _chunk_cells
from hapjax.engine.streams import stream_index
from hapjax.errors import HapjaxError
from hapjax.model.materials import MaterialTable
from hapjax.studies.intervals import Z95

#: The paper's Table I, by number of samples (k + 1): rows true, columns perceived, 400 a row.
PAPER_FILES = {1: "confusion_k0.csv", 5: "confusion_k4.csv"}
#: Header cell of the paper's layout.
CORNER = "true\\perceived"
#: Trials per chunk of `confusion_counts`. On the 2-core CPU 2^15 … 2^16 were fastest
#: (bench/bench_perception.py, --chunk); memory grows linearly with it (~3 MB per 2^14 trials at K=5).
DEFAULT_CHUNK = 1 << 16
#: Upper bound on trials per material (flat trial indices must fit in int32).
MAX_TRIALS = (1 << 31) // 64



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
                     chunk: int = DEFAULT_CHUNK, progress: bool = False, streams: str = "common") -> np.ndarray:
    """Confusion tables of the perception study (paper Table I), for several λ and sample counts.

    Trials are enumerated material-major (all trials of M1, then M2, …) and classified `chunk`
    at a time, so memory follows `chunk`; one compile serves every noise level. The counts do
    not depend on `chunk` (see the module docstring for the keys).

    Args:
      table: the material model, N materials.
      trials: trials per true material (the paper: 400).
      samples: sample counts k+1 to tabulate, e.g. (1, 5) for the paper's k=0 and k=4; all
        come from the same trials (decisions after 1, …, max(samples) samples).
      noises: λ levels; level i draws stream 0 (`streams='common'`) or stream i ('independent').
      seed: base seed.
      chunk: trials per chunk (a few jitted kernel calls each).
      progress: show a tqdm bar on stderr.
      streams: 'common' or 'independent' (`hapjax.engine.rng.STREAMS`).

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
    stream = stream_index(streams, np.arange(len(noises)))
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
                    nxt = (_chunk_cells(table, seed_data, jnp.uint32(stream[s]), jnp.float32(lam),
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
    """Wilson score interval of a binomial proportion (default 95 %): `hapjax.studies.intervals.wilson`.

    Returns:
      (low, high) float64 arrays in [0, 1].
    """
    from hapjax.studies.intervals import wilson

    lo, hi = wilson(np.asarray(successes), np.asarray(n), z)
    return np.asarray(lo, np.float64), np.asarray(hi, np.float64)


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
    from hapjax.engine.runner import atomic_write_text

    p = Path(path)
    atomic_write_text(p, format_confusion_csv(counts))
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
