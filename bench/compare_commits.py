"""Paired throughput and compile time of the fast kernel at two commits, in one run.

    python bench/compare_commits.py OLD_REF NEW_REF [--rounds 3] [--batch 256] [--trials 4096] [--reading nearest]

Each commit is checked out into a temporary worktree; rounds alternate old, new, old, new, …
(each measurement a fresh subprocess with the persistent compilation cache off, one XLA
device), so both see the same moments of a shared machine. Prints every measurement and the
medians: cold compile (lower + compile, tracing included) and touches/s on Scenario II.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

MEASURE = r'''
import json, sys, time, dataclasses, importlib
import numpy as np, jax
import hapjax
from hapjax import run_batch, trial_keys, ExploreConfig, ExploreParams
bp = importlib.import_module(run_batch.__module__).broadcast_params
B, n, fill = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
tab = hapjax.load_table()
sc = dataclasses.replace(hapjax.load_scenario("II", tab), name="")
cfg = ExploreConfig(reading=fill, horizon=100)
p = bp(ExploreParams(), B)
batches = [trial_keys(0, np.arange(i, i + B)) for i in range(0, n, B)]
t0 = time.perf_counter()
exe = run_batch.lower(tab, sc, p, batches[0], cfg, False, "fast", None).compile()
compile_s = time.perf_counter() - t0
jax.block_until_ready(exe(tab, sc, p, batches[0]))
t0 = time.perf_counter(); touches = 0
for k in batches:
    touches += int(np.asarray(exe(tab, sc, p, k).l).sum())
wall = time.perf_counter() - t0
print(json.dumps({"compile_s": compile_s, "touches_per_s": touches / wall, "touches": touches}))
'''


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("old")
    ap.add_argument("new")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--batch", type=int, default=256)
    ap.add_argument("--trials", type=int, default=4096)
    ap.add_argument("--fill", "--reading", dest="fill", default="nearest",
                    help="the reading (any built-in name; default nearest)")
    a = ap.parse_args(argv)
    repo = Path(__file__).resolve().parents[1]
    env = dict(os.environ, HAPJAX_CACHE="off", JAX_ENABLE_COMPILATION_CACHE="false")
    env.pop("XLA_FLAGS", None)
    res = {a.old: [], a.new: []}
    with tempfile.TemporaryDirectory() as tmp:
        trees = {}
        for ref in (a.old, a.new):
            d = Path(tmp) / ref.replace("/", "_")
            subprocess.run(["git", "-C", str(repo), "worktree", "add", "-q", "--detach", str(d), ref], check=True)
            trees[ref] = d
        try:
            for r in range(a.rounds):
                for ref in (a.old, a.new):
                    out = subprocess.run([sys.executable, "-c", MEASURE, str(a.batch), str(a.trials), a.fill],
                                         env=dict(env, PYTHONPATH=str(trees[ref])), cwd=trees[ref],
                                         capture_output=True, text=True, check=True)
                    m = json.loads(out.stdout.strip().splitlines()[-1])
                    res[ref].append(m)
                    print(f"round {r + 1} {ref:>12}: compile {m['compile_s']:.2f} s, "
                          f"{m['touches_per_s']:,.0f} touches/s", flush=True)
        finally:
            for d in trees.values():
                subprocess.run(["git", "-C", str(repo), "worktree", "remove", "--force", str(d)], check=False)
    for ref, ms in res.items():
        print(f"median {ref:>12}: compile {statistics.median(m['compile_s'] for m in ms):.2f} s, "
              f"{statistics.median(m['touches_per_s'] for m in ms):,.0f} touches/s "
              f"({a.rounds} rounds, batch {a.batch}, {a.trials} trials, Scenario II {a.fill})")


if __name__ == "__main__":
    main()
