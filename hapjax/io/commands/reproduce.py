"""`hapjax reproduce`: the paper's results in one command (REPORT.md, figures, CSV/JSON)."""

from __future__ import annotations

from hapjax.io.options import add_force, on_interrupt, parse_seed


def register(sub):
    p = sub.add_parser("reproduce", help="regenerate every published result of the paper under results/")
    p.add_argument("--out", default="results", help="output folder (default: results)")
    p.add_argument("--quick", action="store_true", help="fewer trials, no animation: under a minute, for tests/CI")
    p.add_argument("--seed", default="0", help="base seed, 0..2^32-1 (default 0)")
    p.add_argument("--quiet", action="store_true")
    add_force(p, "another reproduction in --out (other commands' folders inside it are kept)")
    on_interrupt(p, "finished stages are kept (their markers in .stages/); rerun the same command to "
                    "resume from the next stage")
    p.set_defaults(func=run)


def run(args):
    from hapjax.io.draw import DRAW
    from hapjax.studies.reproduce import ReproduceConfig, reproduce

    seed = parse_seed(args.seed)
    cfg = ReproduceConfig.quick(seed) if args.quick else ReproduceConfig(seed=seed)
    reproduce(args.out, cfg, quiet=args.quiet, force=args.force, draw=DRAW)
    return 0
