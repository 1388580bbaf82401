"""A sweep's files: results.csv (statistics per setting), per-setting trial CSVs, streamed setting by setting."""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np

from hapjax.studies.intervals import mean_interval, metric_range
from hapjax.studies.intervals import wilson as _wilson
from hapjax.studies.sweep.plan import Plan
from hapjax.studies.sweep.spec import EXPLORE_COLUMNS, Z95

# ============================================================================ outputs

class Moments:
    """Mean and std of a stream, summed in stream order (identical for any segmentation).

    Sums of x − x₀ and (x − x₀)² (x₀ the first value) are accumulated sequentially in float64
    with `np.cumsum`, so the result depends only on the values and their order.
    """

    def __init__(self):
        self.n, self.shift, self.s1, self.s2 = 0, None, 0.0, 0.0

    def add(self, x) -> None:
        x = np.asarray(x, np.float64).reshape(-1)
        if not x.size:
            return
        if self.shift is None:
            self.shift = float(x[0])
        d = x - self.shift
        self.s1 = float(np.cumsum(np.concatenate([[self.s1], d]))[-1])
        self.s2 = float(np.cumsum(np.concatenate([[self.s2], d * d]))[-1])
        self.n += x.size

    def mean(self) -> float:
        return self.shift + self.s1 / self.n

    def std(self) -> float | None:
        if self.n < 2:
            return None
        return math.sqrt(max(self.s2 - self.s1 * self.s1 / self.n, 0.0) / (self.n - 1))

    def interval(self, lower: float | None = None, upper: float | None = None) -> tuple[float | None, float | None]:
        """95 % interval of the mean by `hapjax.studies.intervals.mean_interval` (None for fewer
        than two values); `lower`/`upper` are the range the values can take."""
        return mean_interval(self.n, self.mean(), self.std(), lower, upper)


def wilson(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """95 % Wilson score interval of a binomial proportion k / n (`hapjax.studies.intervals.wilson`)."""
    return _wilson(int(k), int(n), z)


def fmt(v) -> str:
    """One CSV field: empty for None, shortest repr for floats (float32 kept as float32)."""
    if v is None:
        return ""
    if isinstance(v, (bool, np.bool_)):
        return "1" if v else "0"
    if isinstance(v, np.floating):
        return str(v)
    if isinstance(v, float):
        r = repr(v)          # parameter values as given (0.0, 1.0075); statistics to 10 digits
        return r if len(r) <= 12 else format(v, ".10g")
    return str(v)


def _csv_text(header: Sequence[str], rows: Iterable[Sequence]) -> str:
    """results.csv's text: `fmt` for every cell."""
    from hapjax.engine.runner import csv_text

    return csv_text(header, rows, fmt)


class _AtomicCSV:
    """A CSV written row block by row block through `runner.atomic_file`, moved into place on close."""

    def __init__(self, path: Path, header: Sequence[str]):
        from hapjax.engine.runner import atomic_file

        self._cm = atomic_file(path, "w")
        self.f = self._cm.__enter__()
        self.w = csv.writer(self.f, lineterminator="\n")
        self.w.writerow(header)

    def rows(self, rows) -> None:
        self.w.writerows(rows)

    def close(self) -> None:
        self._cm.__exit__(None, None, None)

    def abort(self) -> None:
        try:
            raise RuntimeError("aborted")
        except RuntimeError as e:
            self._cm.__exit__(type(e), e, e.__traceback__)


def _f32(a) -> list[str]:
    return [str(x) for x in np.asarray(a, np.float32)]


def setting_segments(plan: Plan, s: int):
    """(chunk, lo, hi) slices of the chunks holding setting s's items, in item order."""
    g, pos = (int(x) for x in plan.where[s])
    grp = plan.groups[g]
    a, b = pos * plan.per_setting, (pos + 1) * plan.per_setting
    out = []
    for k in range(a // plan.chunk, (b - 1) // plan.chunk + 1):
        base = k * plan.chunk
        out.append((grp.first_chunk + k, max(a, base) - base, min(b, base + plan.chunk) - base))
    return out


class _ChunkCache:
    """Holds at most one loaded chunk (memory follows the chunk)."""

    def __init__(self, store):
        self.store, self.i, self.data = store, None, None

    def get(self, i):
        if i != self.i:
            self.data = None
            self.data = self.store.load(i)
            self.i = i
        return self.data


def value_columns(plan: Plan, s: int) -> list:
    st = plan.settings[s]
    return [st[n] for n in plan.axis_names]


def explore_header(plan: Plan) -> list[str]:
    h = ["setting", "scenario"] + plan.axis_names + ["trials"]
    for q in ("gamma_per_l", "gamma", "l"):
        h += [f"{q}_mean", f"{q}_std", f"{q}_lo", f"{q}_hi"]
    return h + ["covered_rate", "covered_lo", "covered_hi"]


def confusion_header(plan: Plan) -> list[str]:
    h = ["setting"] + plan.axis_names
    if "samples" not in plan.axis_names:
        h.append("samples")
    h += ["trials", "decisions", "rate", "rate_lo", "rate_hi"]
    for k in range(1, plan.n_samples + 1):
        h += [f"rate_{k}", f"rate_{k}_lo", f"rate_{k}_hi"]
    return h


def _explore_setting(plan: Plan, s: int, cache: _ChunkCache, tw) -> list:
    """Stream setting s (explore): its per-trial rows into `tw`, its results row back."""
    scen = plan.scenario_names[plan.settings[s]["scenario"]]
    acc = {q: Moments() for q in ("gamma_per_l", "gamma", "l")}
    n_cov, t0 = 0, 0
    for i, lo, hi in setting_segments(plan, s):
        seg = {k: v[lo:hi] for k, v in cache.get(i).items()}
        for q in acc:
            acc[q].add(seg[q])
        n_cov += int(np.sum(seg["covered"]))
        if tw:
            n = hi - lo
            tw.rows(zip(*([[v] * n for v in _setting_cells(plan, s)]), [scen] * n, range(t0, t0 + n), seg["l"].tolist(), _f32(seg["gamma"]),
                        _f32(seg["gamma_per_l"]), seg["covered"].astype(np.int8).tolist()))
        t0 += hi - lo
    row = [s, scen] + value_columns(plan, s) + [plan.spec.trials]
    horizon = float(plan.values["max_touches"][s]) if "max_touches" in plan.values else plan.horizon
    for q in ("gamma_per_l", "gamma", "l"):
        row += [acc[q].mean(), acc[q].std(), *acc[q].interval(*metric_range(q, horizon))]
    return row + [n_cov / plan.spec.trials, *wilson(n_cov, plan.spec.trials)]


def _confusion_setting(plan: Plan, s: int, cache: _ChunkCache, tw) -> list:
    """Stream setting s (confusion): per-trial decisions into `tw`, its results row back."""
    k_s, N = int(plan.values["samples"][s]), plan.spec.trials
    correct = np.zeros(plan.n_samples, np.int64)
    item = 0
    for i, lo, hi in setting_segments(plan, s):
        dec = cache.get(i)["decided"][lo:hi]
        idx = item + np.arange(hi - lo)
        m, t = idx // N, idx % N
        correct += np.sum(dec == m[:, None], axis=0)
        if tw:
            pre = _setting_cells(plan, s)
            tw.rows(pre + r for r in
                    np.concatenate([m[:, None] + 1, t[:, None], dec[:, :k_s] + 1], axis=1).tolist())
        item += hi - lo
    n = plan.per_setting
    rate = [(float(c / n), *wilson(int(c), n)) for c in correct]
    row = [s] + value_columns(plan, s) + ([] if "samples" in plan.axis_names else [k_s])
    row += [N, n, *rate[k_s - 1]]
    for k in range(plan.n_samples):
        row += list(rate[k]) if k < k_s else [None, None, None]
    return row


def _setting_cells(plan: Plan, s: int) -> list:
    """The first cells of every row of setting s's trial file: its index and parameter values,
    so that the file alone says which setting it holds."""
    return [s] + [fmt(v) for v in value_columns(plan, s)]


def trial_header(plan: Plan, s: int) -> list[str]:
    """`setting`, the swept parameters, then explore `scenario,trial,l,...` or confusion
    `material,trial,decided_1,...`."""
    pre = ["setting"] + list(plan.axis_names)
    if plan.spec.study == "explore":
        return pre + list(EXPLORE_COLUMNS)
    k_s = int(plan.values["samples"][s])
    return pre + ["material", "trial"] + [f"decided_{k}" for k in range(1, k_s + 1)]


def write_outputs(plan: Plan, store, out: Path) -> list[dict]:
    """Stream every setting's items from the chunk files into results.csv and trials/*.csv.

    At most one chunk is in memory at a time; statistics are accumulated in trial order, so
    the files do not depend on the chunking.

    Returns:
      the results rows as dicts (header -> value), for the plots.
    """
    from hapjax.engine.runner import atomic_write_text

    cache = _ChunkCache(store)
    want_trials = "trials" in plan.spec.outputs
    if want_trials:
        (out / "trials").mkdir(exist_ok=True)
    explore_ = plan.spec.study == "explore"
    header = explore_header(plan) if explore_ else confusion_header(plan)
    one = _explore_setting if explore_ else _confusion_setting
    rows = []
    for s in range(plan.n_settings):
        tw = (_AtomicCSV(out / "trials" / f"setting_{s:04d}.csv", trial_header(plan, s))
              if want_trials else None)
        try:
            rows.append(one(plan, s, cache, tw))
        except BaseException:
            if tw:
                tw.abort()
            raise
        if tw:
            tw.close()
    atomic_write_text(out / "results.csv", _csv_text(header, rows))
    return [dict(zip(header, r)) for r in rows]



