"""`hapjax study FILE.yaml`: run every sub-study of a YAML study file (resumable)."""

from __future__ import annotations

import sys


def register(sub):
    p = sub.add_parser("study", help="run a YAML study file: several sweeps, each in its own subfolder",
                       description="Run every sub-study of a YAML study file (see studies/*.yaml). "
                                   "Rerun the same command to resume after an interruption.")
    p.add_argument("file", metavar="FILE.yaml", help="study file")
    p.add_argument("--out", metavar="DIR", help="output folder (default: the file's 'out:')")
    p.add_argument("--params", metavar="FILE.yaml",
                   help="parameter file: values for every explore sub-study's names it does not set or vary")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.add_argument("--force", "--overwrite", action="store_true", dest="overwrite",
                   help="replace another run in the folder (--overwrite: the older name)")
    p.set_defaults(interrupted="finished chunks are kept in the run folder's .chunks/; "
                               "rerun the same command to resume")
    from hapjax.io.commands.sweep import add_process_args

    add_process_args(p)
    p.set_defaults(func=run)


def run(args):
    from hapjax.io.draw import DRAW
    from hapjax.studies.study_file import run_study

    out = run_study(args.file, out=args.out, quiet=args.quiet, overwrite=args.overwrite, params=args.params,
                    coordinator=args.coordinator, num_processes=args.num_processes,
                    process_id=args.process_id, draw=DRAW)
    from hapjax.engine.processes import process_info
    from hapjax.io.tables import results_table

    if process_info()[0] == 0:
        from hapjax.studies.study_file import load_study

        for sub in load_study(args.file).subs:          # in the file's order
            if (out / sub.name / "results.csv").exists():
                sys.stdout.write(results_table(out / sub.name / "results.csv", limit=8))
    if not args.quiet:
        sys.stderr.write(f"hapjax: study {args.file} -> {out}\n")
    return 0
