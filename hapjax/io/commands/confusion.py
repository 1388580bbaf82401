"""`hapjax confusion`: the perception study of paper Table I (and its noise-level bar figure).

Output layout in --out DIR:

* one noise level (the default λ = 0.5): everything directly in DIR;
* several levels: each level's tables and heatmaps in ``DIR/noise_{λ}/`` (λ written with
  ``%g``: noise_0.25, noise_0.5, noise_1), and ``noise_recognition.png`` in DIR; no table sits
  at the top, so none can be taken for another level's.

Files:

* ``confusion_k{k}.csv`` for each sample count k+1: counts in exactly the paper's layout
  (``true\\perceived,M1..M10``; rows true material, columns perceived);
* ``confusion_k{k}.png``: our table beside the paper's (where the paper has one: λ = 0.5 and
  1 or 5 samples), heatmaps with the counts in the cells;
* ``recognition.csv`` / ``recognition.json``: per material and average recognition, per λ and
  sample count, with 95 % Wilson intervals, and the row total-variation distance to the
  paper's table where it exists;
* ``gaussians.png``: the learned Gaussians P(E|M), P(C|M) (Fig. 5 analogue);
* ``materials.csv``: the material table used.

Setting s of the key convention is the position of λ in --noise (see `hapjax.studies.confusion`).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from hapjax.engine.streams import KEY_RULE, STREAMS
from hapjax.io.options import add_force, on_interrupt

EPILOG = """examples:
  hapjax confusion --out runs/table1                       # the paper's Table I, 400 trials
  hapjax confusion --trials 4000 --samples 1,5 --out runs/t1big
  hapjax confusion --noise 0.25,0.5,1 --trials 1000 --out runs/noise   # + the bar figure
"""


def register(sub):
    import argparse

    p = sub.add_parser("confusion", help="confusion tables of π_per (paper Table I) and recognition vs noise",
                       description=__doc__.splitlines()[0][len("`hapjax confusion`: "):],
                       epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--trials", default="400", metavar="N", help="trials per true material (default 400)")
    p.add_argument("--samples", default="1,5", metavar="K1,K2",
                   help="sample counts k+1 to tabulate (default 1,5: the paper's k=0 and k=4)")
    p.add_argument("--noise", default="0.5", metavar="L1,L2",
                   help="noise levels λ (std as a fraction of μ; default 0.5, the paper's)")
    p.add_argument("--seed", default="0", help="base seed (default 0)")
    p.add_argument("--streams", default="common", choices=STREAMS,
                   help="random numbers: 'common' (default: every noise level draws the same trials) "
                        "or 'independent' (each level its own)")
    p.add_argument("--materials", metavar="FILE", help="a YAML or CSV table (default: the shipped, fitted table)")
    p.add_argument("--chunk", default=None, metavar="C", help="trials per jitted call; memory follows it")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--out", metavar="DIR", help="output folder (required)")
    add_force(p)
    on_interrupt(p, "nothing of this run was written: confusion writes its files once every trial has run; "
                    "rerun the command")
    p.set_defaults(func=run)


#: What `hapjax confusion` writes directly in --out (and what --force may remove there).
OWNED = ("confusion_k*", "noise_*", "noise_recognition.png", "gaussians.png", "materials.csv",
         "recognition.csv", "recognition.json")


def _owned(out: Path) -> list[str]:
    """The OWNED names present in `out` (a noise_* entry only when it is a folder of tables)."""
    if not out.is_dir():
        return []
    return sorted({p.name for pat in OWNED for p in out.glob(pat)
                   if not pat.startswith("noise_*") or (p.is_dir() and any(p.glob("confusion_k*.csv")))})


def _split(text: str, name: str) -> list[str]:
    from hapjax.errors import HapjaxError

    items = [t.strip() for t in str(text).split(",")]
    if not items or any(not t for t in items):
        raise HapjaxError(f"--{name}={text!r}: expected a comma-separated list")
    return items


def _number(text: str, name: str, kind=float):
    from hapjax.errors import HapjaxError

    try:
        return kind(text)
    except ValueError:
        raise HapjaxError(f"--{name}={text!r} is not {'an integer' if kind is int else 'a number'}") from None


def _noise_dir(lam: float) -> str:
    return f"noise_{lam:g}"


def run(args):
    from hapjax.errors import HapjaxError
    from hapjax.model.materials import default_table_metadata, load_table
    from hapjax.studies import confusion as cf

    # ---- validate everything before computing or writing anything
    if args.out is None:
        raise HapjaxError("--out is required (see `hapjax confusion --help`)")
    trials = _number(args.trials, "trials", int)
    samples = [_number(s, "samples", int) for s in _split(args.samples, "samples")]
    noises = [_number(s, "noise", float) for s in _split(args.noise, "noise")]
    seed = _number(args.seed, "seed", int)
    chunk = cf.DEFAULT_CHUNK if args.chunk is None else _number(args.chunk, "chunk", int)
    trials, samples, noises, seed, chunk = cf.validate_study(trials, samples, noises, seed, chunk)
    dirs = [_noise_dir(v) for v in noises]
    if len(set(dirs)) != len(dirs):
        raise HapjaxError(f"--noise={args.noise!r}: duplicate noise level")
    from hapjax.engine.runner import atomic_write_text, claim_folder, file_sha256

    out = Path(args.out)
    table = load_table(args.materials)
    settings = dict(trials=trials, samples=list(samples), noise=list(noises), seed=seed, chunk=chunk,
                    materials=args.materials, materials_sha256=file_sha256(args.materials))
    claim_folder(out, "confusion", settings, _owned(out), force=args.force, dry=True)   # refuse before computing
    if args.materials is None:
        meta = default_table_metadata()
        source = "default table (estimated by fitting the paper's Table I; see `hapjax calibrate`)"
        if meta.get("placeholder"):
            source = "default table (PLACEHOLDER: not yet fitted to the paper's Table I)"
    else:
        meta = {}
        source = f"table {args.materials}"
    paper = cf.paper_confusions() if table.n == 10 else {}

    # ---- compute
    counts = cf.confusion_counts(table, trials, samples=samples, noises=noises, seed=seed, chunk=chunk,
                                 progress=not args.quiet, streams=args.streams)
    rec = cf.recognition(counts)
    results, csv_rows = [], []
    for i, lam in enumerate(noises):
        for j, s in enumerate(samples):
            k = s - 1
            ref = paper.get(s) if lam == 0.5 else None
            tv = cf.row_tv(counts[i, j], ref) if ref is not None else None
            ref_rec = cf.recognition(ref) if ref is not None else None
            mats = []
            for m in range(table.n):
                d = {"material": f"M{m + 1}", "name": table.names[m],
                     "correct": int(rec["correct"][i, j, m]), "trials": int(rec["trials"][i, j, m]),
                     "rate": float(rec["rate"][i, j, m]),
                     "ci95": [float(rec["low"][i, j, m]), float(rec["high"][i, j, m])],
                     "paper_rate": None if ref is None else float(ref_rec["rate"][m]),
                     "tv_paper": None if tv is None else float(tv[m])}
                mats.append(d)
            avg = {"correct": int(rec["average_correct"][i, j]), "trials": int(rec["average_trials"][i, j]),
                   "rate": float(rec["average"][i, j]),
                   "ci95": [float(rec["average_low"][i, j]), float(rec["average_high"][i, j])],
                   "paper_rate": None if ref is None else float(ref_rec["average"]),
                   "tv_paper": None if tv is None else float(tv.mean())}
            sub = "." if len(noises) == 1 else dirs[i]
            results.append({"noise": lam, "setting": i, "samples": s, "k": k,
                            "csv": f"{sub}/confusion_k{k}.csv", "average": avg, "materials": mats})
            for d in mats + [dict(avg, material="average", name="average")]:
                csv_rows.append([f"{lam:g}", s, k, d["material"], d["name"], d["correct"], d["trials"],
                                 f"{d['rate']:.6f}", f"{d['ci95'][0]:.6f}", f"{d['ci95'][1]:.6f}",
                                 "" if d["paper_rate"] is None else f"{d['paper_rate']:.6f}",
                                 "" if d["tv_paper"] is None else f"{d['tv_paper']:.6f}"])

    # ---- write
    import shutil

    from hapjax.io.plots.perception import (
        plot_confusion_pair,
        plot_gaussians,
        plot_noise_bars,
    )

    for name in _owned(out):    # a rerun replaces every file of the last one
        (shutil.rmtree if (out / name).is_dir() else Path.unlink)(out / name)
    written = []

    def level_files(folder: Path, i: int):
        folder.mkdir(parents=True, exist_ok=True)
        for j, s in enumerate(samples):
            k = s - 1
            written.append(cf.write_confusion_csv(counts[i, j], folder / f"confusion_k{k}.csv"))
            ref = paper.get(s) if noises[i] == 0.5 else None
            title = f"λ={noises[i]:g}, {s} sample{'s' if s > 1 else ''} (k={k})"
            plot_confusion_pair(counts[i, j], ref, title, folder / f"confusion_k{k}.png", names=table.names)
            written.append(folder / f"confusion_k{k}.png")

    if len(noises) == 1:
        level_files(out, 0)
    else:
        for i in range(len(noises)):
            level_files(out / dirs[i], i)
        plot_noise_bars(counts, noises, samples, trials, path=out / "noise_recognition.png")
        written.append(out / "noise_recognition.png")
    plot_gaussians(table, out / "gaussians.png")
    written.append(out / "gaussians.png")
    atomic_write_text(out / "materials.csv", table.to_csv())
    written.append(out / "materials.csv")

    header = ["noise", "samples", "k", "material", "name", "correct", "trials", "rate",
              "ci95_low", "ci95_high", "paper_rate", "tv_paper"]
    atomic_write_text(out / "recognition.csv", "".join(",".join(map(str, r)) + "\n" for r in [header] + csv_rows))
    written.append(out / "recognition.csv")
    doc = {
        "study": "hapjax confusion (paper Table I; noise levels: the paper's bar figure)",
        "trials_per_material": trials, "samples": list(samples), "noise": list(noises), "seed": seed,
        "chunk": chunk,
        "streams": args.streams,
        "key_convention": KEY_RULE["confusion", args.streams] + ("" if args.streams == "common" else
                                                                 "; setting = position of λ in noise")
                          + "; normals = jax.random.normal(trial_key, (max(samples), 2))",
        "noise_model": "e' ~ N(mu_E, sqrt(sigma_E^2 + (noise*mu_E)^2)), likewise C; clean classifier, MAP, "
                       "ties to the lowest index",
        "layout": {"dirs": {f"{v:g}": ("." if len(noises) == 1 else dirs[i]) for i, v in enumerate(noises)}},
        "table": {"source": source, "file": args.materials, "names": list(table.names), "metadata": meta},
        "paper_average": {str(s): float(cf.recognition(t)["average"]) for s, t in paper.items()},
        "results": results,
    }
    atomic_write_text(out / "recognition.json", json.dumps(doc, indent=1, default=_json_default) + "\n")
    written.append(out / "recognition.json")

    # ---- summary
    w = sys.stdout.write
    w(f"hapjax confusion: {trials} trials per material, samples {','.join(map(str, samples))}, "
      f"λ {','.join(f'{v:g}' for v in noises)}, seed {seed}; {source}\n")
    for r in results:
        a = r["average"]
        line = (f"  λ={r['noise']:<5g} {r['samples']:>3} sample{'s' if r['samples'] > 1 else ' '} (k={r['k']}): "
                f"average recognition {100 * a['rate']:5.1f} % [{100 * a['ci95'][0]:.1f}, {100 * a['ci95'][1]:.1f}]")
        if a["tv_paper"] is not None:
            line += f"  paper {100 * a['paper_rate']:.2f} %, mean row TV to the paper {a['tv_paper']:.3f}"
        w(line + "\n")
    w(f"  wrote {len(written)} files to {out}/\n")
    return 0


def _json_default(x):
    import numpy as np

    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    return str(x)
