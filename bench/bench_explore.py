"""Throughput of the exploration kernels: `hapjax bench --what explore` (see hapjax/bench.py).

Kept as a script for old instructions; it runs the suite's exploration part, side by side in one
process: the NumPy reference loop, the dense JAX kernel, the incremental kernel and the fast
(windowed) kernel, at several batch sizes, interleaved repeats, medians and ratios, compile time
and peak memory; rows are appended to results/bench/suite.csv with a throughput plot. The rows
of the first kernel's measurements (before the windowed kernel) stay in results/bench/explore.csv.

    python bench/bench_explore.py [--trials 4096] [--batches 64,256,1024] [--repeats 3]
"""

import sys

from hapjax.io.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", "--what", "explore", *sys.argv[1:]]))
