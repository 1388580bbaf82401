"""`hapjax bench`: the benchmark suite (exploration and perception throughput, side by side)."""

from __future__ import annotations

import sys

from hapjax.io.options import DefaultsHelp, add_force, on_interrupt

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
                                     "by side; CSV and a throughput plot",
                       description="Time hapjax's kernels against a NumPy loop and the dense reference: "
                                   "exploration touches per second and perception samples per second, the "
                                   "median of interleaved repeats after a compile. Appends the rows to "
                                   "OUT/suite.csv and rewrites OUT/BENCH.md and OUT/throughput.png.",
                       formatter_class=DefaultsHelp)
    p.add_argument("--what", default="all", metavar="WHAT",
                   help="comma-separated: explore, perception, start (time to first result, CLI and API, cold "
                        "and warm), sweep (a sweep against explore of the same trials); both = explore,perception; "
                        "all = every one")
    p.add_argument("--scenario", default="II", help="exploration scenario: I, II, III or a file")
    p.add_argument("--fill", default="nearest", metavar="NAME",
                   help="reading of unvisited voxels of the exploration rows (default nearest): %(fills)s")
    p.add_argument("--trials", type=int, default=4096, help="trials per timed exploration run")
    p.add_argument("--batches", default="64,256,1024",
                   help="exploration batch sizes (trials per compiled call), comma-separated")
    p.add_argument("--kernels", default="fast,incremental",
                   help="exploration kernels timed at every batch size: fast, incremental")
    p.add_argument("--readings", default=None, metavar="NAMES", help="other readings timed as `hapjax explore` runs them (the generic "
                   "kernel), comma-separated (names or FILE.py:NAME), e.g. nearest-decay,examples/my_reading.py:knn3")
    p.add_argument("--policies", default=None, metavar="NAMES", help="policies other than pi_tar timed the same way, comma-separated, "
                   "e.g. greedy-uncertain,random-neighbour,edge-oracle")
    p.add_argument("--reading-trials", type=int, default=4096, metavar="N", help="trials per timed run of each --readings row")
    p.add_argument("--dense-trials", type=int, default=8,
                   help="trials of the dense reference kernel, one batch (the × dense column; 0: skip)")
    p.add_argument("--numpy-trials", type=int, default=3,
                   help="trials of the plain NumPy loop (the × NumPy column; 0: skip)")
    p.add_argument("--max-touches", type=int, default=100, help="horizon of every exploration trial")
    p.add_argument("--perception-trials", type=int, default=1_000_000,
                   help="classified trials per timed perception run (5 samples each)")
    p.add_argument("--chunks", default="16384,65536,262144",
                   help="perception chunk sizes (trials per compiled call), comma-separated")
    p.add_argument("--start-trials", type=int, default=8, help="trials of the time-to-first-result rows")
    p.add_argument("--sweep-settings", type=int, default=200, help="settings of the sweep row")
    p.add_argument("--sweep-trials", type=int, default=100, help="trials per setting of the sweep row")
    p.add_argument("--repeats", type=int, default=3, help="timed repeats, interleaved (≥ 3; median reported)")
    p.add_argument("--out", default="results/bench", help="folder of suite.csv (appended), BENCH.md and throughput.png")
    add_force(p, "the suite in --out (its suite.csv history too)")
    on_interrupt(p, "nothing of this run was written: bench writes its rows once every one is timed; "
                    "rerun the command")
    p.set_defaults(func=run)


#: What `hapjax bench` writes in --out (and what --force may remove there).
OWNED = ("suite.csv", "BENCH.md", "throughput.png")


def run(args):
    from pathlib import Path

    from hapjax.errors import HapjaxError
    from hapjax.model.settings import PARAMS
    from hapjax.studies import bench

    PARAMS["fill"].parse(args.fill)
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
    from hapjax.engine.runner import claim_folder

    # every bench run into one folder is the same suite (its rows accumulate in suite.csv)
    claim_folder(args.out, "bench", {}, OWNED, force=args.force, adopt=True, dry=True)
    say = lambda m: print(f"  {m}", file=sys.stderr, flush=True)  # noqa: E731
    rows = []
    if "start" in what:           # first: fresh processes, before this one has grown
        rows += bench.start(args.scenario, args.start_trials, repeats=args.repeats, progress=say)
    if "explore" in what:
        rows += bench.explore(args.scenario, args.fill, args.trials, _ints(args.batches), kernels,
                              args.dense_trials, args.numpy_trials, args.repeats, args.max_touches, progress=say,
                              readings=[r.strip() for r in (args.readings or "").split(",") if r.strip()],
                              reading_trials=args.reading_trials,
                              policies=[q.strip() for q in (args.policies or "").split(",") if q.strip()])
    if "perception" in what:
        rows += bench.perception(args.perception_trials, 5, _ints(args.chunks), repeats=args.repeats, progress=say)
    if "sweep" in what:
        rows += bench.sweep(args.scenario, args.sweep_settings, args.sweep_trials, repeats=args.repeats, progress=say)
    print(bench.format_rows(rows))
    claim_folder(args.out, "bench", {}, OWNED, force=args.force, adopt=True)
    command = "hapjax " + " ".join(sys.argv[1:]) if sys.argv and sys.argv[0].endswith("hapjax") else "hapjax bench"
    for f in bench.write(rows, Path(args.out), command):
        print(f"wrote {f}")
    return 0
