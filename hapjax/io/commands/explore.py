"""`hapjax explore`: exploration trials of one scenario, Table II layout, paths and visit maps."""

from __future__ import annotations

import csv
import io
import json
import sys
from pathlib import Path

from hapjax.errors import HapjaxError
from hapjax.io.options import add_force, on_interrupt, parse_seed


def add_scenario_args(p, several: bool = False) -> None:
    """--scenario, --start, --task: one scenario (explore) or several (sweep), read by `scenario_args`."""
    what = "I, II, III, a YAML shape file, or an integer .npy map of material numbers 1..N (M1 is 1)"
    if several:
        p.add_argument("--scenario", metavar="I|II|III|FILE", action="append",
                       help=f"scenario(s) for explore (default I): {what}; repeat or comma-separate "
                            "for several")
    else:
        p.add_argument("--scenario", required=True, metavar="I|II|III|FILE", help=what)
    every = " of every --scenario (scenarios with their own: a study file)" if several else ""
    p.add_argument("--start", metavar="X,Y,Z",
                   help=f"start voxel{every}, 0-based coordinates (required for .npy maps; "
                        "overrides a YAML file's or built-in's)")
    p.add_argument("--task", metavar="A,B",
                   help=f"the two task materials{every}: names, M<k> or numbers k (1-based, as in "
                        ".npy maps), e.g. M8,M10 or silicone,wood (required for .npy maps; "
                        "overrides a YAML file's or built-in's)")


def scenario_args(args) -> list:
    """--scenario (one, or several comma-separated or repeated) with --start and --task, as
    scenario entries (`hapjax.model.scenarios.scenario_entry`); None when no --scenario."""
    from hapjax.model.scenarios import scenario_entry

    raw = args.scenario
    if raw is None:
        if args.start is not None or args.task is not None:
            raise HapjaxError("--start and --task need --scenario (the scenario they belong to)")
        return None
    names = [x.strip() for a in raw for x in a.split(",")] if isinstance(raw, list) else [raw]
    return [scenario_entry(n, start=args.start, task=args.task) for n in names]


def register(sub):
    p = sub.add_parser("explore", help="run exploration trials of a scenario (Table II, Fig. 7)")
    add_scenario_args(p)
    p.add_argument("--trials", type=int, default=10)
    p.add_argument("--reading", metavar="NAME", help="reading of unvisited voxels (default nearest): %(readings)s")
    p.add_argument("--fill", metavar="NAME", help="the older name of --reading: %(fills)s")
    p.add_argument("--policy", default=None, metavar="NAME",
                   help="next-touch rule (default pi_tar, the paper's): %(policies)s")
    p.add_argument("--u-sigma", type=float, default=None, help="σ of nearest-decay and decay-omega (default 1.25)")
    p.add_argument("--tie", default=None, metavar="RULE", help="argmax tie rule (default first): %(ties)s")
    p.add_argument("--noise", type=float, default=None, help="λ, sensor noise (Table II: 0)")
    p.add_argument("--seed", default="0", help="base seed, 0..2^32-1 (default 0)")
    p.add_argument("--max-touches", type=int, default=None, help="touch limit per trial (default 100)")
    p.add_argument("--params", metavar="FILE.yaml",
                   help="parameter file: traced parameters, reading and policy (e.g. a fit's best.yaml); "
                        "--set and the flags above win over it")
    p.add_argument("--set", metavar="NAME=VALUE", action="append", default=[], dest="sets",
                   help="one parameter of `hapjax sweep --list-params` for this run (repeatable)")
    p.add_argument("--materials", metavar="FILE", help="material table (default: shipped fitted table)")
    p.add_argument("--chunk", type=int, default=None,
                   help="trials per compiled batch (default 2048 on the window kernel, 4096 on the generic kernel)")
    p.add_argument("--trace", action="store_true", help="write trace.csv: every touch's voxel and samples")
    p.add_argument("--quiet", action="store_true")
    p.add_argument("--out", required=True, help="output folder")
    add_force(p)
    on_interrupt(p, "nothing of this run was written: explore writes its files once every trial has run, "
                    "and cannot resume; rerun the command")
    p.set_defaults(func=run)


#: What `hapjax explore` writes in --out (and what --force may remove there).
OWNED = ("trials.csv", "trace.csv", "table2.csv", "summary.json", "scenario.png", "path_trial0.png")


def _write(path: Path, text: str):
    from hapjax.engine.runner import atomic_write_text

    atomic_write_text(path, text)


def run(args):
    from hapjax.io import checks

    # what needs neither JAX nor the model first: a user's mistake is answered at once
    checks.at_least_one(args.trials, "trials")
    checks.materials_file(args.materials)
    checks.scenario_file(args.scenario)
    checks.out_folder(args.out)
    from hapjax.io.plots import worker

    figures = worker.start(2)        # before JAX is imported: matplotlib's import beside JAX's
    from hapjax.model.materials import load_table
    from hapjax.model.scenarios import load_entry
    from hapjax.model.settings import PARAMS
    from hapjax.studies.simulate import simulate, table2_rows

    if args.trials < 1:
        raise HapjaxError(f"trials={args.trials} must be ≥ 1")
    args.seed = parse_seed(args.seed)
    from hapjax.studies import params_file

    # defaults < --params FILE < --set NAME=VALUE < the flags of this command
    flags = {"noise": args.noise, "tie": args.tie, "policy": args.policy, "reading": args.reading,
             "fill": args.fill, "max_touches": args.max_touches, "u_sigma": args.u_sigma}
    given = params_file.parse_params({k: v for k, v in flags.items() if v is not None}, "")
    values = params_file.merge(params_file.as_values(args.params), params_file.parse_assignments(args.sets),
                               given)
    _, static = params_file.split(values)
    args.policy = static.get("policy", PARAMS["policy"].default)
    args.tie = static.get("tie", PARAMS["tie"].default)
    args.reading = static.get("reading")
    args.fill = None
    params = params_file.explore_params(values)
    args.noise = float(params.noise)
    args.max_touches = int(params.max_touches)
    table = load_table(args.materials)
    sc = load_entry(scenario_args(args)[0], table)
    from hapjax.engine.runner import claim_folder, file_sha256

    settings = {k: v for k, v in sorted(vars(args).items())
                if k not in ("out", "quiet", "force", "func", "interrupted", "command")}
    for k in ("scenario", "materials"):   # a file argument: what it holds, not only its name
        settings[f"{k}_sha256"] = file_sha256(settings.get(k))
    out = Path(args.out)
    claim_folder(out, "explore", settings, OWNED, force=args.force, dry=True)   # refuse before computing
    # the visit map needs every touch, so keep the trace internally even without --trace
    run_ = simulate(sc, args.trials, table=table, params=params, reading=args.reading, policy=args.policy,
                    fill=args.fill, tie=args.tie, noise=args.noise, max_touches=args.max_touches, seed=args.seed,
                    chunk=args.chunk, trace=True, progress=not args.quiet)
    reading = run_.config.reading
    label = reading if args.policy == "pi_tar" else f"{reading}, {args.policy}"
    claim_folder(out, "explore", settings, OWNED, force=args.force)
    for name in OWNED:          # explore cannot resume: a rerun replaces every file of the last one
        (out / name).unlink(missing_ok=True)
    counts = run_.visit_counts()      # the figures first: helpers draw them while the data is written
    plain, plots = worker.plain_scenario(sc), "hapjax.io.plots.explore"
    figures.draw(plots, "figure_scenarios", [plain], out / "scenario.png", counts=[counts],
                 fill_label=f"({label}, {run_.n} trials)", names=table.names, trials=run_.n)
    figures.draw(plots, "figure_path", plain, run_.path[0], run_.l[0], out / "path_trial0.png",
                 title=f"Scenario {sc.name}, trial 0 ({label})", names=table.names)
    _write(out / "trials.csv", run_.trials_csv())
    if args.trace:
        _write(out / "trace.csv", run_.trace_csv())
    rows = table2_rows(run_)
    present = set().union(*rows)
    cols = [c for c in ("row", "l", "gamma", "gamma_per_l", "paper_l", "paper_gamma", "paper_gamma_per_l")
            if c in present]
    buf = io.StringIO()
    w = csv.DictWriter(buf, cols, lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
    _write(out / "table2.csv", buf.getvalue())
    summ = run_.summary()
    summ.update(scenario=sc.name, reading=reading, policy=args.policy, fill=reading, tie=args.tie,
                noise=args.noise, seed=args.seed, max_touches=args.max_touches,
                u_sigma=float(params.u_sigma),
                params={k: float(v) for k, v in vars(run_.params).items()}, params_file=args.params)
    _write(out / "summary.json", json.dumps(summ, indent=2) + "\n")
    figures.wait()
    s = summ
    print(f"scenario {sc.name} ({label}), {run_.n} trials: l = {s['l']['mean']:.1f} ± {s['l']['std']:.1f}, "
          f"Γ = {s['gamma']['mean']:.2f} ± {s['gamma']['std']:.2f}, Γ/l = {s['gamma_per_l']['mean']:.3f} "
          f"± {s['gamma_per_l']['std']:.3f} cm, covered {100 * s['covered_rate']:.1f} %")
    print(f"wrote {out}/trials.csv, table2.csv, summary.json, scenario.png, path_trial0.png"
          + (", trace.csv" if args.trace else ""), file=sys.stderr)
    return 0
