"""`hapjax sweep`: run the Cartesian product of parameter values, or a design's rows (resumable, reproducible)."""

from __future__ import annotations

import sys

from hapjax.engine.streams import STREAMS

EPILOG = """examples:
  hapjax sweep --study explore --scenario II --trials 20 --set noise=0:1:5 --out runs/noise
  hapjax sweep --study explore --trials 10 --set beta=4.5,9,18 --set fill=nearest,prior --out runs/b
  hapjax sweep --study confusion --trials 400 --set noise=0,0.25,0.5,1 --set samples=1,5 --out runs/c
  hapjax sweep --study explore --scenario I,II --trials 20 --design points.csv --out runs/d
  hapjax sweep --study explore --scenario my_map.npy --start 3,5,0 --task M8,M10 --trials 20 \
               --set noise=0,0.5 --out runs/mine        # your own map: material numbers 1..N
  hapjax sweep --list-params

Rerun the same command after an interruption to resume; a different command into the same
--out is refused unless --force.

several JAX processes (hosts), one command each; chunk i runs on process i % P, process 0
writes the outputs (the same files as one process; see docs/scaling.md):
  hapjax sweep ... --coordinator host0:4321 --num-processes 2 --process-id 0 --out /shared/run
  hapjax sweep ... --coordinator host0:4321 --num-processes 2 --process-id 1 --out /shared/run"""


def add_process_args(p) -> None:
    """--coordinator, --num-processes, --process-id (all three or none), for sweep and study."""
    g = p.add_argument_group("several JAX processes (all three or none; see docs/scaling.md)")
    g.add_argument("--coordinator", metavar="HOST:PORT",
                   help="process 0's address; it listens on PORT")
    g.add_argument("--num-processes", metavar="P", help="how many processes share the run")
    g.add_argument("--process-id", metavar="K", help="this process, 0..P-1")


def register(sub):
    import argparse

    p = sub.add_parser("sweep", help="sweep parameters over a Cartesian product (resumable)",
                       description=__doc__.splitlines()[0][len("`hapjax sweep`: "):],
                       epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--study", metavar="{explore,confusion}", help="which study to sweep")
    from hapjax.io.commands.explore import add_scenario_args

    add_scenario_args(p, several=True)
    p.add_argument("--materials", metavar="FILE", help="material table (default: the shipped table)")
    p.add_argument("--trials", metavar="N", help="trials per setting (confusion: per material)")
    p.add_argument("--set", metavar="NAME=VALUES", action="append", default=[], dest="sets",
                   help="values of one parameter: v1,v2,… or start:stop:num (repeatable)")
    p.add_argument("--design", metavar="FILE.csv",
                   help="explicit settings instead of --set: a header of parameter names, one row "
                        "per setting (names not given keep their defaults)")
    p.add_argument("--params", metavar="FILE.yaml",
                   help="parameter file: values for the names the sweep does not vary (e.g. a fit's best.yaml)")
    p.add_argument("--seed", default="0", help="base seed (default 0)")
    p.add_argument("--streams", default="common", choices=STREAMS,
                   help="random numbers: 'common' (default: trial t of every setting draws the same numbers) "
                        "or 'independent' (each setting its own)")
    p.add_argument("--chunk", default=None, help="items per chunk: memory follows it (default: explore 512, confusion 65536)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--force", "--overwrite", action="store_true", dest="overwrite",
                   help="replace another run in the folder (--overwrite: the older name)")
    p.set_defaults(interrupted="finished chunks are kept in the run folder's .chunks/; "
                               "rerun the same command to resume")
    p.add_argument("--out", metavar="DIR", help="output folder")
    p.add_argument("--list-params", action="store_true", help="print every parameter and exit")
    add_process_args(p)
    p.set_defaults(func=run)


def run(args):
    from hapjax.engine.processes import check_args
    from hapjax.errors import HapjaxError
    from hapjax.studies.sweep import (
        execute,
        list_params,
        make_spec,
        parse_set,
        prepare_sweep,
    )

    if args.list_params:
        sys.stdout.write(list_params())
        return 0
    for opt in ("study", "trials", "out"):
        if getattr(args, opt) is None:
            raise HapjaxError(f"--{opt} is required (see `hapjax sweep --help`)")
    procs = check_args(args.coordinator, args.num_processes, args.process_id)
    from hapjax.io.commands.explore import scenario_args

    scen = scenario_args(args)
    sets, design = [parse_set(s) for s in args.sets], args.design
    if args.params:
        from hapjax.studies import params_file
        from hapjax.studies.sweep import check_study

        sets, design = params_file.sweep_inputs(params_file.load_params(args.params), sets, design,
                                                check_study(args.study))
    spec = make_spec(args.study, args.trials, sets, scenarios=scen,
                     materials=args.materials, seed=args.seed, design=design, streams=args.streams)
    plan, store = prepare_sweep(spec, args.out, args.chunk, args.overwrite, coordinator=procs[0],
                                num_processes=procs[1], process_id=procs[2])
    from hapjax.io.draw import DRAW

    out = execute(plan, store, overwrite=args.overwrite, quiet=args.quiet, desc="sweep", draw=DRAW)
    if store.process_index == 0:
        from hapjax.io.tables import results_table

        sys.stdout.write(results_table(out / "results.csv"))
    if not args.quiet and store.process_index == 0:
        sys.stderr.write(f"hapjax: {plan.n_settings} settings × {spec.trials} trials -> {out}\n")
    return 0
