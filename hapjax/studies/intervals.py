"""The one rule for the 95 % interval of every mean hapjax reports.

`summary.json` (explore), a sweep's `results.csv`, `recognition.csv`/`.json` (confusion) and
REPORT.md all take their intervals from here, so the same trials give the same interval in every
file.

The rule, by what the metric can take:

* a rate (covered, recognition: a count of successes out of n) — the Wilson score interval
  (`wilson`). It stays in [0, 1] and keeps its coverage near 0 and 1, where the normal interval
  does not.
* a mean of values bounded on both sides (l, the touches of a trial, lies in [0, horizon]) — a
  Student-t interval on the logit of the mean scaled to [0, 1], mapped back (`mean_interval`
  with `lower` and `upper`).
* a mean of values bounded below only (Γ ≥ 0 and Γ/l ≥ 0) — a Student-t interval on the log of
  the mean, mapped back (`mean_interval` with `lower`).
* anything else — the Student-t interval, mean ± t(0.975, n−1)·s/√n.

Why transformed t intervals: far from a bound they are the t interval to first order (the delta
method: the standard error of g(x̄) is g'(x̄)·s/√n, and the map back undoes g), so nothing changes
where the plain interval was already honest. Near a bound they shrink the side toward it and
never cross it; a t interval clipped to the range would instead claim a width the data do not
support on that side and lose coverage. They need nothing but n, the mean and the standard
deviation, so a sweep can stream its statistics chunk by chunk. When every value is the same the
interval is that value (a mean on a bound implies every value on it).
"""

from __future__ import annotations

import math
from functools import lru_cache
from pathlib import Path

import numpy as np

#: Two-sided 95 % normal quantile, for the Wilson intervals.
Z95 = 1.959963984540054


def wilson(successes, n, z: float = Z95):
    """Wilson score interval of a binomial proportion (default 95 %).

    Args:
      successes, n: counts and trials, ints or broadcastable arrays; n = 0 gives [0, 1].

    Returns:
      (low, high): floats for scalar input, else float64 arrays, in [0, 1]; low is exactly 0
      when there are no successes and high exactly 1 when every trial succeeded.
    """
    scalar = np.ndim(successes) == 0 and np.ndim(n) == 0
    x = np.asarray(successes, np.float64)
    nn = np.asarray(n, np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        p = x / nn
        z2 = z * z
        d = 1.0 + z2 / nn
        centre = (p + z2 / (2 * nn)) / d
        half = z * np.sqrt(p * (1 - p) / nn + z2 / (4 * nn * nn)) / d
        lo = np.where(x <= 0, 0.0, np.clip(centre - half, 0.0, 1.0))
        hi = np.where(x >= nn, 1.0, np.clip(centre + half, 0.0, 1.0))
    lo, hi = np.where(nn > 0, lo, 0.0), np.where(nn > 0, hi, 1.0)
    return (float(lo), float(hi)) if scalar else (lo, hi)


#: t(0.975, ν) for ν = 1 … 10000 (`hapjax/data/t975.npy`, float64): `scipy.special.stdtrit`'s
#: values, what `scipy.stats.t.ppf` gives, kept so that a run's statistics import no SciPy
#: (0.2–0.35 s at every start). Written by `python -m hapjax.studies.intervals`; the tests hold
#: it to SciPy bit for bit.
T975_FILE = Path(__file__).resolve().parents[1] / "data" / "t975.npy"
T975_MAX_DF = 10_000


@lru_cache(maxsize=1)
def _t975() -> np.ndarray:
    return np.load(T975_FILE)


def t_quantile(n: int) -> float:
    """t(0.975, n − 1), the 95 % two-sided Student-t quantile for a mean of n values."""
    df = int(n) - 1
    if 1 <= df <= T975_MAX_DF:
        return float(_t975()[df - 1])
    from scipy.special import stdtrit  # beyond the table

    return float(stdtrit(df, 0.975))


def write_t975(path: Path = T975_FILE) -> None:
    """Write the table of `t_quantile` from SciPy."""
    from scipy.special import stdtrit

    np.save(path, stdtrit(np.arange(1, T975_MAX_DF + 1), 0.975).astype(np.float64))


def mean_interval(n: int, mean: float, std: float | None, lower: float | None = None,
                  upper: float | None = None) -> tuple[float | None, float | None]:
    """95 % interval of a mean of `n` values with sample std `std` (ddof = 1), by the rule above.

    Args:
      n, mean, std: the sample size, mean and standard deviation (None or n < 2: no interval).
      lower, upper: the range the values can take (None: unbounded on that side).

    Returns:
      (low, high), inside [lower, upper]; (None, None) for fewer than two values.
    """
    if std is None or n < 2:
        return None, None
    se = float(std) / math.sqrt(n)
    t = t_quantile(n)
    m = float(mean)
    if se == 0.0:
        return m, m
    if lower is not None and upper is not None:
        w = float(upper) - float(lower)
        p = (m - lower) / w
        if not 0.0 < p < 1.0:         # a mean on a bound: every value is on it
            return m, m
        theta, s = math.log(p / (1 - p)), se / (w * p * (1 - p))
        expit = lambda v: 1.0 / (1.0 + math.exp(-v))  # noqa: E731
        return lower + w * expit(theta - t * s), lower + w * expit(theta + t * s)
    if lower is not None or upper is not None:
        sign, b = (1.0, float(lower)) if lower is not None else (-1.0, float(upper))
        d = sign * (m - b)
        if d <= 0.0:
            return m, m
        theta, s = math.log(d), se / d
        a, c = b + sign * math.exp(theta - t * s), b + sign * math.exp(theta + t * s)
        return (a, c) if sign > 0 else (c, a)
    return m - t * se, m + t * se


def metric_range(metric: str, horizon: float | None = None) -> tuple[float | None, float | None]:
    """The range an exploration metric's per-trial values can take (the bounds of its interval).

    Args:
      metric: 'l' (touches, in [0, horizon]), 'gamma' or 'gamma_per_l' (cm, ≥ 0), else unbounded.
      horizon: max_touches of the run, the upper bound of l.
    """
    if metric == "l":
        return 0.0, (None if horizon is None else float(horizon))
    if metric in ("gamma", "gamma_per_l"):
        return 0.0, None
    return None, None


def describe(values, lower: float | None = None, upper: float | None = None) -> dict:
    """Mean, std (ddof = 1) and 95 % interval of `values` (1-D), as {'mean', 'std', 'lo', 'hi'}."""
    x = np.asarray(values, np.float64).reshape(-1)
    n = x.size
    m = float(np.mean(x)) if n else float("nan")
    sd = float(np.std(x, ddof=1)) if n > 1 else None
    lo, hi = mean_interval(n, m, sd, lower, upper)
    return {"mean": m, "std": sd, "lo": lo, "hi": hi}


if __name__ == "__main__":
    write_t975()
