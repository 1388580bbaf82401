"""`hapjax explore`: exploration trials of one scenario, Table II layout, paths and visit maps."""

from __future__ import annotations

import csv
import io
import json
import os
import sys
from pathlib import Path


def register(sub):
    p = sub.add_parser("explore", help="run exploration trials of a scenario (Table II, Fig. 7)")
    p.add_argument("--scenario", required=True, help="I, II, III, a YAML shape file or an integer .npy map")
    p.add_argument("--start", help="start voxel x,y,z (required for .npy, overrides YAML)")
    p.add_argument("--task", help="task materials a,b, e.g. M8,M10 (required for .npy)")
    p.add_argument("--trials", type=int, default=10)
    p.add_argument("--reading", metavar="NAME", help="reading of unvisited voxels: nearest (default), prior, "
                   "nearest-face, nearest-decay, nearest-all, decay-omega, or FILE.py:NAME")
    p.add_argument("--fill", choices=("nearest", "prior"), help="the older name of --reading (nearest, prior)")
    p.add_argument("--policy", default="pi_tar", metavar="NAME",
                   help="next-touch rule: pi_tar (default, the paper's), greedy-uncertain, random-neighbour, edge-oracle")
    p.add_argument("--u-sigma", type=float, default=None, help="σ of nearest-decay and decay-omega (default 1.25)")
    p.add_argument("--tie", default="first", choices=("first", "random"), help="argmax tie rule")
    p.add_argument("--noise", type=float, default=0.0, help="λ, sensor noise (Table II: 0)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--max-touches", type=int, default=100)
    p.add_argument("--materials", metavar="FILE", help="material table (default: shipped fitted table)")
    p.add_argument("--chunk", type=int, default=None,
                   help="trials per compiled batch (default 256 on the window kernel, 4096 on the generic kernel)")
    p.add_argument("--trace", action="store_true", help="write trace.csv: every touch's voxel and samples")
    p.add_argument("--quiet", action="store_true")
    p.add_argument("--out", required=True, help="output folder")
    p.set_defaults(func=run)


def _write(path: Path, text: str):
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def run(args):
    from hapjax.io import checks

    # what needs neither JAX nor the model first: a user's mistake is answered at once
    checks.at_least_one(args.trials, "trials")
    checks.materials_file(args.materials)
    checks.scenario_file(args.scenario)
    checks.out_folder(args.out)
    from hapjax.model.materials import load_table
    from hapjax.model.params import PARAMS
    from hapjax.model.scenarios import load_scenario
    from hapjax.studies.simulate import simulate, table2_rows

    PARAMS["noise"].parse(args.noise)
    PARAMS["max_touches"].parse(args.max_touches)
    from hapjax.model.params import ExploreParams

    params = ExploreParams() if args.u_sigma is None else ExploreParams(u_sigma=PARAMS["u_sigma"].parse(args.u_sigma))
    table = load_table(args.materials)
    sc = load_scenario(args.scenario, table, start=args.start, task=args.task)
    from hapjax.engine.runner import check_out_folder

    out = check_out_folder(args.out)
    # the visit map needs every touch, so keep the trace internally even without --trace
    run_ = simulate(sc, args.trials, table=table, params=params, reading=args.reading, policy=args.policy,
                    fill=args.fill, tie=args.tie, noise=args.noise, max_touches=args.max_touches, seed=args.seed,
                    chunk=args.chunk, trace=True, progress=not args.quiet)
    reading = run_.config.reading
    label = reading if args.policy == "pi_tar" else f"{reading}, {args.policy}"
    out.mkdir(parents=True, exist_ok=True)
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
                u_sigma=float(params.u_sigma))
    _write(out / "summary.json", json.dumps(summ, indent=2) + "\n")
    counts = run_.visit_counts()
    from hapjax.io.plots.explore import figure_scenarios, plot_path

    figure_scenarios([sc], out / "scenario.png", counts=[counts], fill_label=f"({label}, {run_.n} trials)")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(3.4, 5))
    plot_path(ax, sc, run_.path[0], run_.l[0], title=f"Scenario {sc.name}, trial 0 ({label})")
    fig.tight_layout()
    fig.savefig(out / "path_trial0.png", dpi=150)
    plt.close(fig)
    s = summ
    print(f"scenario {sc.name} ({label}), {run_.n} trials: l = {s['l']['mean']:.1f} ± {s['l']['std']:.1f}, "
          f"Γ = {s['gamma']['mean']:.2f} ± {s['gamma']['std']:.2f}, Γ/l = {s['gamma_per_l']['mean']:.3f} "
          f"± {s['gamma_per_l']['std']:.3f} cm, covered {100 * s['covered_rate']:.1f} %")
    print(f"wrote {out}/trials.csv, table2.csv, summary.json, scenario.png, path_trial0.png"
          + (", trace.csv" if args.trace else ""), file=sys.stderr)
    return 0
