"""Throughput of π_per: `hapjax bench --what perception` (see hapjax/bench.py).

Kept as a script for old instructions: the NumPy classifier, `classify.classify_batch` and the
whole `confusion_counts` driver at each chunk size, interleaved repeats, medians; rows appended
to results/bench/suite.csv with a throughput plot. The rows this script wrote before the suite
stay in results/bench/perception.csv.

    python bench/bench_perception.py [--perception-trials 1000000] [--chunks 16384,65536,262144]
"""

import sys

from hapjax.io.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", "--what", "perception", *sys.argv[1:]]))
