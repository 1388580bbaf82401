"""`hapjax reproduce`: the paper's results in one command (REPORT.md, figures, CSV/JSON)."""

from __future__ import annotations


def register(sub):
    p = sub.add_parser("reproduce", help="regenerate every published result of the paper under results/")
    p.add_argument("--out", default="results", help="output folder (default: results)")
    p.add_argument("--quick", action="store_true", help="fewer trials, no animation: under a minute, for tests/CI")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=run)


def run(args):
    from hapjax.studies.reproduce import ReproduceConfig, reproduce

    cfg = ReproduceConfig.quick(args.seed) if args.quick else ReproduceConfig(seed=args.seed)
    reproduce(args.out, cfg, quiet=args.quiet)
    return 0
