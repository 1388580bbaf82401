"""REPORT.md's "Can the paper's model give the paper's Table II?", from a Table II fit's folder.

The section is computed from the study folder `studies/table2_fit/` under the report's folder
(`hapjax study studies/table2_fit.yaml`, `hapjax.studies.fit`): per reading its best
configuration, that configuration's validation (fresh trials, another seed) beside the paper's
six Table II means, how many of the paper's standard errors away each is, and whether its paths
still follow the edge. Nothing here is written by hand: without the folder the section says
how to make it.
"""

from __future__ import annotations

import csv
from pathlib import Path

import yaml

FIT_DIR = Path("studies") / "table2_fit"
#: |z| at or below this is "within the paper's noise" (a 95 % band of its ten-trial means)
Z_OK = 2.0
#: the paper's claim for its paths (Section V): Γ/l below 1 cm in every scenario
EDGE_CM = 1.0
SCENARIOS = ("I", "II", "III")


def _rows(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _fits(folder: Path) -> list[tuple[str, Path]]:
    """(sub-study name, folder) of every finished fit (a validation.csv beside its history)."""
    if not folder.is_dir():
        return []
    return [(p.name, p) for p in sorted(folder.iterdir())
            if (p / "validation.csv").exists() and (p / "history.csv").exists() and (p / "best.yaml").exists()]


def _changed(best: dict) -> str:
    """The best configuration's numbers that differ from the paper's (SPEC defaults)."""
    from hapjax.model.settings import PARAMS

    out = []
    for k, v in best.items():
        if k in ("reading", "policy", "tie") or k not in PARAMS:
            continue
        d = PARAMS[k].default
        if isinstance(v, float) and abs(v - float(d)) > 1e-9 * max(1.0, abs(float(d))):
            out.append(f"{k} {v:.4g} ({float(d):g})")
    return ", ".join(out) or "the paper's parameters"


def _at_edge(best: dict, config: dict, tol: float = 0.02) -> list[str]:
    """The fitted names whose best value lies within `tol` of its box's end on the fit's own
    [0, 1] scale (`FitMethod.encode` of `config.yaml`'s boxes): where the fit pressed against
    the box."""
    from hapjax.studies.fit import FitMethod

    boxes = {n: tuple(float(v) for v in b) for n, b in config.get("parameters", {}).items() if n in best}
    if not boxes:
        return []
    m = FitMethod(names=tuple(boxes), bounds=tuple(boxes.values()), fixed=(), scenarios=(), trials=1,
                  population=1, generations=1)
    out = []
    for (name, (lo, hi)), u in zip(boxes.items(), m.encode(best)):
        if u <= tol:
            out.append(f"{name} at its low end {lo:g}")
        elif u >= 1.0 - tol:
            out.append(f"{name} at its high end {hi:g}")
    return out


def _validated_z2(path: Path) -> float:
    """Σ z² of l and Γ/l over the scenarios of a fit's validation.csv."""
    return sum(float(r["z"]) ** 2 for r in _rows(path) if r["quantity"] in ("l", "gamma_per_l"))


def z2_noise(path: Path, trials: int | None = None) -> float:
    """The sampling noise (one standard deviation) of a validation's Σ z², by the delta method:
    each z = (mean − paper) / se_paper carries s = (std / √n) / se_paper, so Var z² ≈ 4 z² s² +
    2 s⁴. `trials`: the noise Σ z² would carry with that many trials (the fit's own objective,
    at its trials per member) instead of the validation's."""
    var = 0.0
    for r in _rows(path):
        if r["quantity"] in ("l", "gamma_per_l"):
            n = int(r["trials"]) if trials is None else int(trials)
            s = float(r["std"]) / n ** 0.5 / float(r["paper_se"])
            z = float(r["z"])
            var += 4 * z * z * s * s + 2 * s ** 4
    return var ** 0.5


def _second_seeds(folder: Path, name: str) -> list[tuple[str, float, float | None, float | None]]:
    """(folder, best fit objective, validated Σ z², its noise) of the same reading's fit in every
    sibling study folder `table2_fit_*` (another seed of the same fit)."""
    from hapjax.studies.fit import best_of, read_history

    out = []
    for other in sorted(folder.parent.glob(folder.name + "_*")):
        p = other / name
        if (p / "history.csv").exists():
            obj = float(best_of(read_history(p / "history.csv"))["objective"])
            v = p / "validation.csv"
            out.append((other.name, obj, *((_validated_z2(v), z2_noise(v)) if v.exists() else (None, None))))
    return out


def _seed_words(other: tuple, total: float, total_sd: float, obj_sd: float | None) -> str:
    """A sentence on another seed's fit of the same reading (`_second_seeds`): its numbers, and
    how far its validated Σ z² lies from this one's, in the two validations' combined noise and
    in the fit objective's own (`obj_sd`, at the fit's trials per member)."""
    oname, obj, v, sd = other
    seed = oname.rpartition("_")[2].removeprefix("seed")
    out = f" Seed {seed} ({oname}): best objective {obj:.1f}"
    if v is None:
        return out + "."
    both = (sd * sd + total_sd * total_sd) ** 0.5
    k = abs(v - total) / both if both > 0 else float("inf")
    out += (f", validated Σ z² {v:.1f} ± {sd:.1f}: {abs(v - total):.1f} from this seed's, {k:.1f} × the "
            f"validations' combined noise")
    if obj_sd:
        out += f" and {abs(v - total) / (2 ** 0.5 * obj_sd):.1f} × the two fit objectives' (at their trials)"
    return out + "."


def _unfinished(folder: Path, done: set) -> list[str]:
    """The study's fits (its `config.yaml`) without a finished validation, each with how many of
    its generations its history holds."""
    cfg = folder / "config.yaml"
    subs = (yaml.safe_load(cfg.read_text()) or {}).get("studies", {}) if cfg.exists() else {}
    out = []
    for name, sub in subs.items():
        if name in done or not isinstance(sub, dict) or sub.get("method") != "cmaes":
            continue
        hist = folder / name / "history.csv"
        gens = len({r["generation"] for r in _rows(hist)}) if hist.exists() else 0
        out.append(f"`{name}` ({gens} of {sub.get('generations', '?')} generations)")
    return out


def fit_section(out_dir) -> list[str]:
    """The section's Markdown lines (`out_dir`: the folder REPORT.md is written to)."""
    L = ["## Can the paper's model give the paper's Table II?\n"]
    folder = None if out_dir is None else Path(out_dir) / FIT_DIR
    fits = _fits(folder) if folder is not None else []
    if not fits:
        L.append("A CMA-ES fit of the model's free numbers to the paper's six Table II means "
                 "(`hapjax study studies/table2_fit.yaml`, written to `studies/table2_fit/` under this "
                 "folder) answers it; it has not been run into this folder.\n")
        return L
    from hapjax.studies.fit import best_of, read_history
    from hapjax.studies.params_file import load_params

    L.append("For each reading of unvisited voxels, CMA-ES (pycma) fitted the eight π_tar parameters, the "
             "stop rule's coverage fraction and the reading's σ where it has one "
             "([studies/table2_fit.yaml](../studies/table2_fit.yaml)) to the paper's six Table II means, in the "
             "paper's standard errors (its σ / √10; Γ/l's printed σ floored at 0.05). The best configuration "
             "was then run on fresh trials (another seed); those numbers are below, each with z = (ours − "
             f"paper) / paper's standard error. *Follows the edge*: mean Γ/l under {EDGE_CM:g} cm in all "
             "three scenarios (the paper's claim for its paths).\n")
    L.append("| reading | trials | I: l | I: Γ/l | II: l | II: Γ/l | III: l | III: Γ/l | Σ z² | follows the edge |")
    L.append("|---|---|---|---|---|---|---|---|---|---|")
    from hapjax.studies.simulate import PAPER_MEANS

    L.append("| **paper** | 10 | " + " | ".join(f"{PAPER_MEANS[s]['l']} | {PAPER_MEANS[s]['gamma_per_l']}"
                                              for s in SCENARIOS) + " | | |")
    summary, configs = [], []
    for name, p in fits:
        val = {(r["scenario"], r["quantity"]): r for r in _rows(p / "validation.csv")}
        if not all((s, q) in val for s in SCENARIOS for q in ("l", "gamma_per_l")):
            continue
        cells, zs = [], {}
        for s in SCENARIOS:
            for q, nd in (("l", 1), ("gamma_per_l", 3)):
                r = val[s, q]
                z = float(r["z"])
                zs[s, q] = z
                cells.append(f"{float(r['mean']):.{nd}f} ({z:+.1f})")
        gpl = [float(val[s, "gamma_per_l"]["mean"]) for s in SCENARIOS]
        edge = all(g < EDGE_CM for g in gpl)
        total = sum(z * z for z in zs.values())
        trials = val["I", "l"]["trials"]
        L.append(f"| `{name}` | {trials} | " + " | ".join(cells) + f" | {total:.1f} | {'yes' if edge else 'no'} |")
        hist = read_history(p / "history.csv")
        best = load_params(p / "best.yaml")
        summary.append((name, total, zs, edge, len(hist), best_of(hist)))
        cfg = yaml.safe_load((p / "config.yaml").read_text()) if (p / "config.yaml").exists() else {}
        edge_names = _at_edge(best, cfg or {})
        total_sd = z2_noise(p / "validation.csv")
        fit_trials = (cfg or {}).get("trials")
        obj_sd = z2_noise(p / "validation.csv", fit_trials) if fit_trials else None
        seeds = "".join(_seed_words(o, total, total_sd, obj_sd) for o in _second_seeds(folder, name))
        configs.append(f"- `{name}` ({len(hist)} configurations evaluated, best objective "
                       f"{float(best_of(hist)['objective']):.1f}"
                       + (f" ± {obj_sd:.1f} at its {fit_trials} trials a member" if obj_sd else "")
                       + f" on the fit's own trials, validated Σ z² "
                       f"{total:.1f} ± {total_sd:.1f}): {_changed(best)}; "
                       + (f"at the box's edge: {', '.join(edge_names)}; " if edge_names else "")
                       + f"[best.yaml]({FIT_DIR.as_posix()}/{name}/best.yaml), "
                       f"[validation.csv]({FIT_DIR.as_posix()}/{name}/validation.csv)." + seeds)
    if not summary:
        return L[:1] + ["The fit folder holds no finished validation.\n"]
    L.append("\nEach cell: the validated mean (its z in brackets). The best configuration of each reading, "
             "the numbers that moved from the paper's (default in brackets); each ± is one standard "
             "deviation of sampling noise (delta method from the validation's spread, at its trials or "
             "at the fit's):\n")
    L += configs
    L.append("")
    ok = [s for s in summary if all(abs(z) <= Z_OK for z in s[2].values())]
    if ok:
        names = ", ".join(f"`{s[0]}`" for s in ok)
        L.append(f"**Yes**: {names} matches all six means within {Z_OK:g} of the paper's standard errors"
                 + (" and its paths follow the edge." if all(s[3] for s in ok) else
                    ", though not every one of them follows the edge.")
                 + " SPEC's default reading should be weighed against it: the paper's Table II is within "
                   "reach of the model read that way.\n")
    else:
        close = min(summary, key=lambda s: s[1])
        zl = sum(z * z for (sc, q), z in close[2].items() if q == "l")
        zg = sum(z * z for (sc, q), z in close[2].items() if q == "gamma_per_l")
        worst = max(close[2].items(), key=lambda kv: abs(kv[1]))
        L.append(f"**No configuration found matches all six within {Z_OK:g} standard errors.** The closest is "
                 f"`{close[0]}` (Σ z² = {close[1]:.1f}: {zl:.1f} from l, {zg:.1f} from Γ/l); what gives way is "
                 f"{'l' if zl > zg else 'Γ/l'}, the furthest being Scenario {worst[0][0]}'s "
                 f"{'l' if worst[0][1] == 'l' else 'Γ/l'} at {worst[1]:+.1f} standard errors.\n")
    pending = _unfinished(folder, {n for n, _ in fits})
    if pending:
        L.append("Not finished in this folder: " + ", ".join(pending) + "; `hapjax study "
                 "studies/table2_fit.yaml` resumes them from their last finished generation.\n")
    L.append("Every configuration each fit evaluated, per scenario, with the paper's ten trials and each "
             "reading's best fit (the region each reading can attain), and the fits' convergence:\n")
    for s in SCENARIOS:
        if (folder / f"region_{s}.png").exists():
            L.append(f"![region {s}]({FIT_DIR.as_posix()}/region_{s}.png)")
    if (folder / "convergence.png").exists():
        L.append(f"![convergence]({FIT_DIR.as_posix()}/convergence.png)")
    L.append("")
    return L
