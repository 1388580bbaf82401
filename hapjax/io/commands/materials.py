"""`hapjax materials`: print the material table as CSV."""

from __future__ import annotations

import sys


def register(sub):
    p = sub.add_parser("materials", help="print the material table as CSV (material,name,mu_E,sigma_E,mu_C,sigma_C)")
    p.add_argument("--materials", metavar="FILE", help="a YAML or CSV table (default: the shipped, fitted table)")
    p.set_defaults(func=run)


def run(args):
    from hapjax.model.materials import load_table

    sys.stdout.write(load_table(args.materials).to_csv(numbered=True))
    return 0
