"""Throughput of the π_per confusion classifier: classified samples per second.

Not a test. Times 10⁶ trials × 5 samples (λ = 0.5, the shipped table), compile excluded,
median of `--repeats` runs, in chunks of `--chunk` trials:

* ``classify_batch``: `hapjax.confusion.classify_batch` on pre-built keys, chunk by chunk
  (decisions copied back to the host for every chunk);
* ``confusion_counts``: the whole study driver (trial keys from the key convention, classify,
  count on device), 10⁵ trials per material.

Prints one line per measurement and appends rows to ``results/bench/perception.csv``
(created with its header if missing). Run from the repository root::

    python bench/bench_perception.py [--trials 1000000] [--samples 5] [--chunk 65536 ...]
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
import jax.numpy as jnp
import numpy as np

from hapjax import confusion
from hapjax.materials import load_table

HEADER = ["timestamp", "what", "trials", "samples", "chunk", "repeats", "median_s", "min_s",
          "samples_per_s", "jax", "cpu_count", "load_avg_1min", "host"]


def _time(fn, repeats: int) -> list[float]:
    fn()  # compile and warm up
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return out


def bench_classify(table, trials: int, n_samples: int, chunk: int, repeats: int) -> list[float]:
    n = table.n
    base = jax.random.key(0)
    idx = jnp.arange(trials, dtype=jnp.uint32)
    keys = jax.jit(jax.vmap(lambda i: jax.random.fold_in(base, i)))(idx)
    mats = (jnp.arange(trials, dtype=jnp.int32) % n)
    noise = jnp.full((trials,), 0.5, jnp.float32)
    pad = -trials % chunk  # equal chunks: one compile
    if pad:
        keys = jnp.concatenate([keys, keys[:pad]])
        mats = jnp.concatenate([mats, mats[:pad]])
        noise = jnp.concatenate([noise, noise[:pad]])
    parts = [(mats[i:i + chunk], noise[i:i + chunk], keys[i:i + chunk])
             for i in range(0, trials + pad, chunk)]
    jax.block_until_ready(parts)

    def run():
        outs = [confusion.classify_batch(table, m, z, k, n_samples) for m, z, k in parts]
        return [np.asarray(o) for o in outs]

    return _time(run, repeats)


def bench_counts(table, trials: int, n_samples: int, chunk: int, repeats: int) -> list[float]:
    per = max(1, trials // table.n)
    return _time(lambda: confusion.confusion_counts(table, per, samples=(1, n_samples), noises=(0.5,),
                                                    seed=0, chunk=chunk), repeats)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=1_000_000)
    ap.add_argument("--samples", type=int, default=5)
    ap.add_argument("--chunk", type=int, nargs="+", default=[confusion.DEFAULT_CHUNK])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--what", choices=["classify_batch", "confusion_counts", "both"], default="both")
    ap.add_argument("--out", default="results/bench/perception.csv")
    a = ap.parse_args(argv)
    if a.repeats < 3:
        ap.error("--repeats must be >= 3")
    table = load_table(None)
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    new = not out.exists()
    whats = ["classify_batch", "confusion_counts"] if a.what == "both" else [a.what]
    with out.open("a", newline="") as fh:
        w = csv.writer(fh)
        if new:
            w.writerow(HEADER)
        for chunk in a.chunk:
            for what in whats:
                fn = bench_classify if what == "classify_batch" else bench_counts
                ts = fn(table, a.trials, a.samples, chunk, a.repeats)
                trials = a.trials if what == "classify_batch" else (a.trials // table.n) * table.n
                med = statistics.median(ts)
                rate = trials * a.samples / med
                load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
                print(f"{what:>16}  chunk {chunk:>8}  {trials} trials x {a.samples} samples: "
                      f"median {med:.3f} s (min {min(ts):.3f}) -> {rate / 1e6:.1f} M samples/s "
                      f"[load {load:.1f}]", flush=True)
                w.writerow([datetime.now(timezone.utc).isoformat(timespec="seconds"), what, trials,
                            a.samples, chunk, a.repeats, f"{med:.4f}", f"{min(ts):.4f}", f"{rate:.0f}",
                            jax.__version__, os.cpu_count(), f"{load:.2f}", platform.node()])
                fh.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
