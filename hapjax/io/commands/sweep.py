"""`hapjax sweep`: run the Cartesian product of parameter values, or a design's rows (resumable, reproducible)."""

from __future__ import annotations

import sys

EPILOG = """examples:
  hapjax sweep --study explore --scenario II --trials 20 --set noise=0:1:5 --out runs/noise
  hapjax sweep --study explore --trials 10 --set beta=4.5,9,18 --set fill=nearest,prior --out runs/b
  hapjax sweep --study confusion --trials 400 --set noise=0,0.25,0.5,1 --set samples=1,5 --out runs/c
  hapjax sweep --study explore --scenario I,II --trials 20 --design points.csv --out runs/d
  hapjax sweep --list-params

Rerun the same command after an interruption to resume; a different command into the same
--out is refused unless --overwrite."""


def register(sub):
    import argparse

    p = sub.add_parser("sweep", help="sweep parameters over a Cartesian product (resumable)",
                       description=__doc__.splitlines()[0][len("`hapjax sweep`: "):],
                       epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--study", metavar="{explore,confusion}", help="which study to sweep")
    p.add_argument("--scenario", metavar="I|II|III|FILE", action="append",
                   help="scenario(s) for explore (default I); repeat or comma-separate for several")
    p.add_argument("--materials", metavar="FILE", help="material table (default: the shipped table)")
    p.add_argument("--trials", metavar="N", help="trials per setting (confusion: per material)")
    p.add_argument("--set", metavar="NAME=VALUES", action="append", default=[], dest="sets",
                   help="values of one parameter: v1,v2,… or start:stop:num (repeatable)")
    p.add_argument("--design", metavar="FILE.csv",
                   help="explicit settings instead of --set: a header of parameter names, one row "
                        "per setting (names not given keep their defaults)")
    p.add_argument("--seed", default="0", help="base seed (default 0)")
    p.add_argument("--chunk", default=None, help="items per chunk: memory follows it (default: explore 512, confusion 65536)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--overwrite", action="store_true", help="replace another run in --out")
    p.add_argument("--out", metavar="DIR", help="output folder")
    p.add_argument("--list-params", action="store_true", help="print every parameter and exit")
    p.set_defaults(func=run)


def run(args):
    from hapjax.errors import HapjaxError
    from hapjax.studies.sweep import execute, list_params, make_spec, parse_set, prepare_sweep

    if args.list_params:
        sys.stdout.write(list_params())
        return 0
    for opt in ("study", "trials", "out"):
        if getattr(args, opt) is None:
            raise HapjaxError(f"--{opt} is required (see `hapjax sweep --help`)")
    scen = None
    if args.scenario:
        scen = [s.strip() for a in args.scenario for s in a.split(",")]
    spec = make_spec(args.study, args.trials, [parse_set(s) for s in args.sets], scenarios=scen,
                     materials=args.materials, seed=args.seed, design=args.design)
    plan, store = prepare_sweep(spec, args.out, args.chunk, args.overwrite)
    out = execute(plan, store, overwrite=args.overwrite, quiet=args.quiet, desc="sweep")
    if not args.quiet:
        sys.stderr.write(f"hapjax: {plan.n_settings} settings × {spec.trials} trials -> {out}\n")
    return 0
