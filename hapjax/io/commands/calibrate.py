"""`hapjax calibrate`: estimate the material table from the paper's Table I and write it as YAML.

Runs `hapjax.studies.calibrate.fit_table(seed)` (a joint fit of the k=0 and k=4 confusion tables; see
that module for the method) and `hapjax.studies.calibrate.write_table`. The shipped default table
`hapjax/data/materials.yaml` is the output of ``hapjax calibrate --out hapjax/data/materials.yaml --force``.
"""

from __future__ import annotations

import sys
from pathlib import Path

from hapjax.io.options import parse_seed


def register(sub):
    p = sub.add_parser("calibrate", help="fit the material table to the paper's Table I and write it (YAML)",
                       description=__doc__.splitlines()[0][len("`hapjax calibrate`: "):])
    p.add_argument("--out", metavar="FILE", help="output table, .yaml or .yml (required)")
    p.add_argument("--seed", default="0", help="seed of the fit (default 0); same seed → same table")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    p.add_argument("--force", action="store_true", help="replace an existing --out file")
    p.set_defaults(func=run, interrupted="nothing was written: calibrate writes --out once the fit ends; "
                                         "rerun the command")


def run(args):
    from hapjax.errors import HapjaxError

    if args.out is None:
        raise HapjaxError("--out is required (see `hapjax calibrate --help`)")
    seed = parse_seed(args.seed)
    out = Path(args.out)
    if out.suffix.lower() not in (".yaml", ".yml"):
        raise HapjaxError(f"--out={args.out!r}: unknown format {out.suffix!r} (allowed: .yaml, .yml)")
    if out.is_dir():
        raise HapjaxError(f"--out={args.out!r} is a folder, expected a file")
    if not out.parent.is_dir():
        raise HapjaxError(f"--out={args.out!r}: folder {str(out.parent)!r} does not exist")
    if out.exists() and not args.force:
        raise HapjaxError(f"--out={args.out!r} exists; use another --out, or --force to replace it")

    try:
        from hapjax.studies.calibrate import (  # heavy (optax, scipy): only when asked
            fit_table,
            write_table,
        )
    except ImportError as e:
        raise HapjaxError(f"hapjax.studies.calibrate is not available ({e})") from None
    from hapjax.model.materials import load_table

    log = None if args.quiet else (lambda msg: sys.stderr.write(f"calibrate: {msg}\n"))
    table, info = fit_table(seed=seed, log=log)
    write_table(table, info, out)
    load_table(out, expected_n=table.n)  # what was written must read back
    res = info.get("residual") or {}
    line = f"hapjax calibrate: seed {seed} -> {out}"
    if res:
        line += (f"; mean row TV to the paper k=0 {res['mean_tv_k0']:.4f}, k=4 {res['mean_tv_k4']:.4f}; "
                 f"recognition {100 * res['recognition_k0']:.1f} % / {100 * res['recognition_k4']:.1f} % "
                 f"(paper {100 * res['paper_recognition_k0']:.1f} % / {100 * res['paper_recognition_k4']:.1f} %)")
    sys.stdout.write(line + "\n")
    return 0
