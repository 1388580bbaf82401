"""`hapjax bench`: the benchmark suite (exploration and perception throughput, side by side)."""

from __future__ import annotations

import sys

WHAT = ("explore", "perception", "start", "sweep")


def _ints(s):
    from hapjax.errors import HapjaxError

    try:
        v = [int(x) for x in s.split(",") if x.strip()]
    except ValueError:
        raise HapjaxError(f"{s!r} is not a comma-separated list of integers") from None
    if not v or min(v) < 1:
        raise HapjaxError(f"{s!r}: every value must be an integer ≥ 1")
    return v


def register(sub):
    p = sub.add_parser("bench", help="benchmark suite: NumPy loop, dense, incremental and fast kernels side "
                                     "by side; CSV and a throughput plot")
    p.add_argument("--what", default="all", metavar="WHAT",
                   help="comma-separated: explore, perception, start (time to first result, CLI and API, cold "
                        "and warm), sweep (a sweep against explore of the same trials); both = explore,perception; "
                        "all (default) = every one")
    p.add_argument("--scenario", default="II", help="exploration scenario (default II)")
    p.add_argument("--fill", choices=["nearest", "prior"], default="nearest")
    p.add_argument("--trials", type=int, default=4096, help="trials per timed exploration run (default 4096)")
    p.add_argument("--batches", default="64,256,1024", help="exploration batch sizes (default 64,256,1024)")
    p.add_argument("--kernels", default="fast,incremental", help="kernels timed at every batch size")
    p.add_argument("--readings", default="", help="other readings timed as `hapjax explore` runs them (the generic "
                   "kernel), comma-separated (names or FILE.py:NAME), e.g. nearest-decay,examples/my_reading.py:knn3")
    p.add_argument("--policies", default="", help="policies other than pi_tar timed the same way, comma-separated, "
                   "e.g. greedy-uncertain,random-neighbour,edge-oracle")
    p.add_argument("--reading-trials", type=int, default=4096, help="trials per timed run of each --readings row")
    p.add_argument("--dense-trials", type=int, default=8, help="dense-kernel trials, one batch (0: skip)")
    p.add_argument("--numpy-trials", type=int, default=3, help="NumPy-loop trials (0: skip)")
    p.add_argument("--max-touches", type=int, default=100)
    p.add_argument("--perception-trials", type=int, default=1_000_000)
    p.add_argument("--chunks", default="16384,65536,262144", help="perception chunk sizes")
    p.add_argument("--start-trials", type=int, default=8, help="trials of the time-to-first-result rows (default 8)")
    p.add_argument("--sweep-settings", type=int, default=200, help="settings of the sweep row (default 200)")
    p.add_argument("--sweep-trials", type=int, default=100, help="trials per setting of the sweep row (default 100)")
    p.add_argument("--repeats", type=int, default=3, help="timed repeats, interleaved (≥ 3; median reported)")
    p.add_argument("--out", default="results/bench", help="folder of suite.csv (appended) and throughput.png")
    p.set_defaults(func=run)


def run(args):
    from pathlib import Path

    from hapjax.errors import HapjaxError
    from hapjax.studies import bench

    what = {w.strip() for w in args.what.split(",") if w.strip()}
    what = (what - {"both", "all"}) | ({"explore", "perception"} if "both" in what else set()) | (
        set(WHAT) if "all" in what else set())
    if not what or what - set(WHAT):
        raise HapjaxError(f"--what={args.what!r}: allowed {', '.join(WHAT)}, both or all (comma-separated)")
    for name in ("start_trials", "sweep_settings", "sweep_trials"):
        if getattr(args, name) < 1:
            raise HapjaxError(f"--{name.replace('_', '-')}={getattr(args, name)} must be ≥ 1")
    if args.repeats < 3:
        raise HapjaxError(f"--repeats={args.repeats} must be ≥ 3 (the median of at least three runs is reported)")
    kernels = [k.strip() for k in args.kernels.split(",") if k.strip()]
    bad = [k for k in kernels if k not in ("fast", "incremental")]
    if bad:
        raise HapjaxError(f"--kernels: {', '.join(bad)} not allowed (allowed: fast, incremental)")
    from hapjax.engine.runner import check_out_folder

    check_out_folder(args.out)
    say = lambda m: print(f"  {m}", file=sys.stderr, flush=True)  # noqa: E731
    rows = []
    if "start" in what:           # first: fresh processes, before this one has grown
        rows += bench.start(args.scenario, args.start_trials, repeats=args.repeats, progress=say)
    if "explore" in what:
        rows += bench.explore(args.scenario, args.fill, args.trials, _ints(args.batches), kernels,
                              args.dense_trials, args.numpy_trials, args.repeats, args.max_touches, progress=say,
                              readings=[r.strip() for r in args.readings.split(",") if r.strip()],
                              reading_trials=args.reading_trials,
                              policies=[q.strip() for q in args.policies.split(",") if q.strip()])
    if "perception" in what:
        rows += bench.perception(args.perception_trials, 5, _ints(args.chunks), repeats=args.repeats, progress=say)
    if "sweep" in what:
        rows += bench.sweep(args.scenario, args.sweep_settings, args.sweep_trials, repeats=args.repeats, progress=say)
    print(bench.format_rows(rows))
    command = "hapjax " + " ".join(sys.argv[1:]) if sys.argv and sys.argv[0].endswith("hapjax") else "hapjax bench"
    for f in bench.write(rows, Path(args.out), command):
        print(f"wrote {f}")
    return 0
