"""`hapjax reproduce`: the paper's results in one command (REPORT.md, figures, CSV/JSON)."""

from __future__ import annotations

from hapjax.io.options import add_force, on_interrupt, parse_seed


def register(sub):
    p = sub.add_parser("reproduce", help="regenerate every published result of the paper under results/")
    p.add_argument("--out", default="results", help="output folder (default: results)")
    p.add_argument("--quick", action="store_true", help="fewer trials, no animation: under a minute, for tests/CI")
    p.add_argument("--seed", default="0", help="base seed, 0..2^32-1 (default 0)")
    p.add_argument("--params", metavar="FILE.yaml",
                   help="parameter file: the traced parameters of Table II's runs (both readings; the "
                        "file may name no other reading than nearest, nor another policy)")
    p.add_argument("--quiet", action="store_true")
    add_force(p, "another reproduction in --out (other commands' folders inside it are kept)")
    on_interrupt(p, "finished stages are kept (their markers in .stages/); rerun the same command to "
                    "resume from the next stage")
    p.set_defaults(func=run)


def run(args):
    import dataclasses

    from hapjax.io.draw import DRAW
    from hapjax.studies.reproduce import ReproduceConfig, reproduce

    seed = parse_seed(args.seed)
    cfg = ReproduceConfig.quick(seed) if args.quick else ReproduceConfig(seed=seed)
    if args.params:
        from hapjax.errors import HapjaxError
        from hapjax.studies import params_file
        from hapjax.studies.reproduce import FILLS

        traced, static = params_file.split(params_file.load_params(args.params))
        if static.get("policy", "pi_tar") != "pi_tar" or static.get("reading", cfg.default_fill) != cfg.default_fill:
            raise HapjaxError(f"--params {args.params}: reproduce runs pi_tar with the readings "
                              f"{' and '.join(FILLS)} (the file may set their traced parameters); for another "
                              "reading or policy use `hapjax explore --params FILE`")
        cfg = dataclasses.replace(cfg, params=tuple(traced.items()))
    reproduce(args.out, cfg, quiet=args.quiet, force=args.force, draw=DRAW)
    return 0
