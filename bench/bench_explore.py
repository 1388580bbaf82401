"""Throughput of the exploration trial: touches per second, three implementations side by side.

Not a test. Scenario II, fill='nearest', the paper's settings (λ = 0, stop at 95 % coverage or
100 touches), the shipped material table. Touches = Σ l over the trials run; compile excluded
(one warm-up run per configuration first); median of `--repeats` runs.

* ``fast``: `hapjax.simulate(kernel='fast')`, `--trials` trials (default 4096) in chunks of each
  of `--chunks`;
* ``dense``: the dense JAX reference kernel (`kernel='dense'`, O(V²) a touch for 'nearest'), on
  `--dense-trials` trials only — touches per second is a rate, so fewer trials measure the same
  quantity, but with a batch of `--dense-trials` rather than a full chunk (said in the output);
* ``numpy``: `tests/reference.py`'s plain NumPy loop `numpy_trial`, driven by its own RNG, on
  `--numpy-trials` trials (one at a time, float64).

Prints one line per measurement and the ratios, and appends one row per chunk size to
``results/bench/explore.csv`` (created with its header if missing). Run from the repository root::

    python bench/bench_explore.py [--trials 4096] [--chunks 256,1024] [--repeats 3]
"""

from __future__ import annotations

import argparse
import csv
import os
import platform
import statistics
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

import jax
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

import reference as R  # noqa: E402

from hapjax.exploration import simulate  # noqa: E402
from hapjax.materials import default_table  # noqa: E402
from hapjax.params import ExploreParams  # noqa: E402
from hapjax.scenarios import load_scenario  # noqa: E402

HEADER = ["timestamp", "scenario", "fill", "max_touches", "trials", "chunk", "repeats",
          "fast_touches", "fast_median_s", "fast_touches_per_s",
          "dense_trials", "dense_touches", "dense_median_s", "dense_touches_per_s",
          "numpy_trials", "numpy_touches", "numpy_median_s", "numpy_touches_per_s",
          "fast_over_dense", "fast_over_numpy", "dense_over_numpy",
          "jax", "backend", "processor", "nproc", "load_avg_1min", "host"]


def timed(fn, repeats: int):
    """Warm up (compile) once, then time `repeats` runs; returns (median seconds, all, last result)."""
    out = fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), times, out


def bench_jax(sc, table, trials, chunk, kernel, max_touches, repeats):
    def run():
        r = simulate(sc, trials, table=table, fill="nearest", max_touches=max_touches, chunk=chunk,
                     kernel=kernel)
        return int(np.sum(r.l))     # simulate returns NumPy arrays: the work is finished
    med, times, touches = timed(run, repeats)
    return med, times, touches


def bench_numpy(sc, table, trials, max_touches, repeats, seed=0):
    m = np.asarray(sc.materials)
    task = tuple(int(t) for t in sc.task)
    start = np.asarray(sc.start)
    params = ExploreParams(max_touches=max_touches)
    arrays = table.as_numpy()

    def run():
        rng = np.random.default_rng(seed)
        return sum(R.numpy_trial(arrays, m, start, task, params, "nearest", rng)["l"] for _ in range(trials))
    return timed(run, repeats)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=4096, help="fast-kernel trials per run")
    ap.add_argument("--chunks", default="256,1024", help="comma-separated chunk sizes of the fast kernel")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--dense-trials", type=int, default=8, help="dense-kernel trials per run (one batch)")
    ap.add_argument("--numpy-trials", type=int, default=3, help="NumPy-reference trials per run")
    ap.add_argument("--max-touches", type=int, default=100)
    ap.add_argument("--out", default=str(ROOT / "results" / "bench" / "explore.csv"))
    args = ap.parse_args(argv)
    if args.repeats < 3:
        ap.error("--repeats must be ≥ 3 (the median of at least three runs is reported)")
    chunks = [int(c) for c in args.chunks.split(",") if c.strip()]

    table = default_table()
    sc = load_scenario("II", table)
    proc = platform.processor() or platform.machine()
    nproc = os.cpu_count()
    print(f"Scenario II, fill=nearest, max_touches={args.max_touches}; jax {jax.__version__} on "
          f"{jax.default_backend()}, {proc}, {nproc} CPUs; median of {args.repeats}, compile excluded")

    d_med, d_times, d_touch = bench_jax(sc, table, args.dense_trials, args.dense_trials, "dense",
                                        args.max_touches, args.repeats)
    d_tps = d_touch / d_med
    print(f"dense JAX kernel : {args.dense_trials} trials in one batch of {args.dense_trials} "
          f"(not {args.trials}: a rate, measured on fewer trials), {d_touch} touches, "
          f"{d_med:.3f} s → {d_tps:,.0f} touches/s")
    n_med, n_times, n_touch = bench_numpy(sc, table, args.numpy_trials, args.max_touches, args.repeats)
    n_tps = n_touch / n_med
    print(f"NumPy reference  : {args.numpy_trials} trials one by one (own RNG), {n_touch} touches, "
          f"{n_med:.3f} s → {n_tps:,.0f} touches/s")

    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    new = not out.exists()
    with out.open("a", newline="") as f:
        w = csv.writer(f)
        if new:
            w.writerow(HEADER)
        for chunk in chunks:
            f_med, f_times, f_touch = bench_jax(sc, table, args.trials, chunk, "fast", args.max_touches,
                                                args.repeats)
            f_tps = f_touch / f_med
            print(f"fast kernel      : {args.trials} trials, chunk {chunk}, {f_touch} touches, "
                  f"{f_med:.3f} s (runs {', '.join(f'{t:.2f}' for t in f_times)}) → {f_tps:,.0f} touches/s;"
                  f"  fast/dense {f_tps / d_tps:,.1f}×, fast/numpy {f_tps / n_tps:,.1f}×, "
                  f"dense/numpy {d_tps / n_tps:,.2f}×")
            w.writerow([datetime.now(timezone.utc).isoformat(timespec="seconds"), "II", "nearest",
                        args.max_touches, args.trials, chunk, args.repeats,
                        f_touch, f"{f_med:.4f}", f"{f_tps:.1f}",
                        args.dense_trials, d_touch, f"{d_med:.4f}", f"{d_tps:.1f}",
                        args.numpy_trials, n_touch, f"{n_med:.4f}", f"{n_tps:.1f}",
                        f"{f_tps / d_tps:.2f}", f"{f_tps / n_tps:.2f}", f"{d_tps / n_tps:.3f}",
                        jax.__version__, jax.default_backend(), proc, nproc,
                        f"{os.getloadavg()[0]:.2f}", platform.node()])
            f.flush()
    print(f"appended {len(chunks)} row(s) to {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
