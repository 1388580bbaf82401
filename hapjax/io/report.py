"""REPORT.md for `hapjax reproduce`: each published result, the paper's numbers beside ours."""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path

import numpy as np

from hapjax.model.materials import MATERIAL_NAMES

#: The SPEC, in the source tree beside the package (absent from an installed wheel).
SPEC_FILE = Path(__file__).resolve().parents[2] / "docs" / "SPEC.md"


def spec_link(out_dir=None) -> str | None:
    """The SPEC's address relative to the folder REPORT.md is written to (None: no SPEC here)."""
    import os

    if not SPEC_FILE.exists():
        return None
    return Path(os.path.relpath(SPEC_FILE, Path(out_dir or ".").resolve())).as_posix()

#: Where hapjax departs from (or fills a gap in) the paper's text; (what, why, SPEC lines).
DEPARTURES = (
    ("Material table μ_E, σ_E, μ_C, σ_C estimated by fitting both published confusion tables",
     "the paper's values come from figures of Xu et al. (2013) that are not available", "L25-L30"),
    ("Noise q ~ N(0, λ·μ) with λ = 0.5 read as a standard deviation",
     "the paper writes N(0, μ/2) without saying variance or deviation", "L34-L37"),
    ("Noise-level study at λ ∈ {0.25, 0.5, 1.0}", "the paper's bar figure and its levels are lost", "L38-L39"),
    ("Inhibition exponent read as (1−d)^(β−1)",
     "the printed (1−d)^(1−β) grows without bound as d → 1 and cannot stay in [0, 1]", "L43-L47"),
    ("U normalised by log N; Ω with a = silicone, b = wood", "eq. uncertainty_level/omega, made explicit", "L48-L50"),
    ("3-D Sobel as scipy.ndimage.sobel, edge-replicate padding, s_norm = 16",
     "the paper cites an operator 'analogous to' Bhattacharya (1996) without the kernel", "L51-L54"),
    ("Each map clipped to [1e-6, 1 − 1e-6] before its Beta log-density; ties to the lowest index",
     "Beta(3,1) is 0 at S = 0, so without clipping a map without saliency is a tie of zeros", "L57-L60"),
    ("Unvisited voxels: two readings, `prior` (literal) and `nearest`; the default is decided by measurement",
     "the paper does not say what Ω and U an untouched voxel has", "L61-L70"),
    ("Stop rule: 95 % of benchmark voxels within Chebyshev distance 1 of a visited voxel, or 100 touches",
     "the paper gives l per trial but no stop rule", "L78-L80"),
    ("Scenario shapes (straight edge, arch, disk) reconstructed from the text and start voxels",
     "the scenario figures are lost", "L87-L93"),
)


def _pct(x):
    return f"{100 * x:.1f} %"


def _f(x, n=2):
    return f"{x:.{n}f}"


def _why_l_section(ladder, out_dir) -> list[str]:
    """REPORT's "Why l is twice the paper's": the ladder (stage `ladder`) and, when the readings
    study has been run into this folder, its table."""
    if not ladder:
        return []
    L = ["## Why l is twice the paper's\n",
         "Under `nearest` the path follows the edge closely (Γ/l below the paper's) but takes about twice "
         "its touches. The mechanism, the *ladder*: after the path steps forward on one side of the edge, "
         "the unvisited voxel it left behind across the edge has known contrast on both sides, so its Sobel "
         "response is the highest of the voxels not yet touched, and the next touch goes there — two touches "
         f"per cm of edge. In trial 0 of Scenario I ({ladder['l']} touches over {ladder.get('edge_columns', '?')} "
         f"columns x of the 30 cm edge), {ladder['crossings']} of its {ladder['steps']} steps cross the edge, "
         f"{ladder['crossings_at_max_S']} of them to the untouched voxel of highest S. The Sobel at a voxel "
         "ignores the voxel's own Ω, so no fill of Ω alone removes the step: one touch per cm needs the voxel "
         "flanked by visited ones discouraged through U or I — the wider readings of U below.\n"]
    if ladder.get("figure_touch") is not None:
        L.append("![ladder](figures/ladder_S.png)\n")
    csv_path = None if out_dir is None else Path(out_dir) / "studies" / "readings" / "compare" / "results.csv"
    if csv_path is None or not csv_path.exists():
        L.append("The readings study (`hapjax study studies/readings.yaml`, written to "
                 "`studies/readings/` under this folder) compares every reading and policy; it has not been "
                 "run into this folder.\n")
        return L
    import csv

    from hapjax.io.plots.readings import setting_label

    rows = list(csv.DictReader(open(csv_path)))
    by = {}
    for r in rows:
        by.setdefault(setting_label(r), {})[r["scenario"]] = r
    trials = rows[0]["trials"] if rows else "?"
    L.append(f"Every reading and policy of the readings study ({trials} trials a setting, "
             "[results.csv](studies/readings/compare/results.csv), "
             "[figure](studies/readings/compare/l_vs_gamma_per_l.png)); mean l and Γ/l (cm), the paper's "
             "Table II means in the first row:\n")
    L.append("| setting | I: l | I: Γ/l | II: l | II: Γ/l | III: l | III: Γ/l |")
    L.append("|---|---|---|---|---|---|---|")
    paper = {"I": (31.2, 0.2), "II": (50.2, 0.6), "III": (47.2, 0.2)}
    L.append("| **paper** | " + " | ".join(f"{paper[n][0]} | {paper[n][1]}" for n in ("I", "II", "III")) + " |")
    for lab, per in by.items():
        cells = []
        for n in ("I", "II", "III"):
            r = per.get(n)
            cells += ([_f(float(r["l_mean"]), 1), _f(float(r["gamma_per_l_mean"]), 3)] if r else ["", ""])
        L.append(f"| {lab} | " + " | ".join(cells) + " |")
    both = [lab for lab, per in by.items()
            if all(n in per and abs(float(per[n]["l_mean"]) / paper[n][0] - 1) <= 0.15
                   and float(per[n]["gamma_per_l_mean"]) <= paper[n][1] for n in ("I", "II", "III"))]
    L.append("\nSettings with l within 15 % of the paper's *and* Γ/l at or below it in all three scenarios: "
             + (", ".join(f"`{b}`" for b in both) if both else "none") + ". `edge-oracle` knows the map: "
             "its l is the lower bound under the stop rule.\n")
    L.append("![readings](studies/readings/compare/l_vs_gamma_per_l.png)\n")
    return L


def render(cfg, results: dict, out_dir=None) -> str:
    """Markdown report from the JSON results of the reproduce stages (`out_dir`: the folder it is
    written to, where the readings study's results are looked for)."""
    L = []
    link = spec_link(out_dir)
    spec_ref = f"[SPEC]({link})" if link else "SPEC (docs/SPEC.md of the hapjax source)"
    quick = cfg.explore_trials < 1000
    L.append("# hapjax: reproduction of Martins, Ferreira & Dias (IROS 2014)\n")
    L.append(f"Written by `hapjax reproduce{' --quick' if quick else ''}` (seed {cfg.seed}). "
             "Every number below is measured by this run; the paper's numbers are from its Tables I and II. "
             f"The model's readings of what the paper leaves open are fixed in {spec_ref}; "
             "see *Departures* at the end.\n")
    if quick:
        L.append("> **Quick run**: fewer trials than the full reproduction; intervals are wide. "
                 "Run `hapjax reproduce` for the full numbers.\n")

    conf = results.get("confusion", {})
    expl = results.get("explore", {})
    fill = cfg.default_fill
    # ---------------------------------------------------------------- headline
    L.append("## Headline: the paper's numbers beside ours\n")
    L.append("| result | paper | hapjax | difference |")
    L.append("|---|---|---|---|")
    for k in (0, 4):
        r = conf.get(f"stats_k{k}")
        if r:
            p = conf["paper"][f"k{k}"]["recognition"]
            L.append(f"| Table I average recognition, {1 if k == 0 else 5} sample{'s' if k else ''} "
                     f"(k={k}, {r['trials']} trials/material) | {_pct(p)} | {_pct(r['recognition'])} | "
                     f"{100 * (r['recognition'] - p):+.1f} points |")
            L.append(f"| Table I mean row TV distance to the paper (k={k}) | 0 | {_f(r['mean_tv'], 3)} | |")
    for name in ("I", "II", "III"):
        e = expl.get(f"{fill}/{name}")
        if e:
            s, p = e["summary"], e["paper"]
            L.append(f"| Table II Scenario {name}: Γ/l (cm), μ over {s['trials']} trials | {p['gamma_per_l']} | "
                     f"{_f(s['gamma_per_l']['mean'], 3)} | {s['gamma_per_l']['mean'] - p['gamma_per_l']:+.3f} |")
            L.append(f"| Table II Scenario {name}: l (touches) | {p['l']} | {_f(s['l']['mean'], 1)} | "
                     f"×{s['l']['mean'] / p['l']:.2f} |")
    L.append("")

    # ---------------------------------------------------------------- materials
    mat = results.get("materials", {})
    L.append("## Material table (estimated, not the paper's)\n")
    L.append("The paper's 40 Gaussian parameters come from figures of Xu, Loeb & Fishel (ICRA 2013) that "
             "are not available. hapjax's default table is **estimated by fitting both published confusion "
             "tables at once** under the SPEC's noise model; `hapjax calibrate --out FILE` reruns the fit. "
             "Values: [`materials.csv`](materials.csv); figure: [Fig. 5 analogue](figures/fig5_gaussians.png).\n")
    prov = mat.get("provenance") or {}
    fit = prov.get("fit") if isinstance(prov, dict) else None
    free = fit.get("not_constrained") if isinstance(fit, dict) else None
    if isinstance(free, dict) and free.get("materials"):
        L.append(f"What Table I does not pin down: {', '.join(free['materials'])} are {free.get('why', '')}. "
                 "Their values here are one of many that fit equally well; read results that depend on "
                 "them (Scenario II's silicone, for one) with that in mind.\n")
    if fit:
        L.append("How it was made:\n")
        L.append("```")
        for k, v in fit.items():
            if isinstance(v, (dict, list)):
                import json
                v = json.dumps(v)
            L.append(f"{k}: {v}")
        L.append("```\n")
    L.append("![Fig. 5](figures/fig5_gaussians.png)\n")

    # ---------------------------------------------------------------- Table I
    if conf:
        L.append("## Table I: confusion tables (λ = 0.5)\n")
        L.append(f"Counts of {cfg.confusion_trials} trials per true material (rows) and perceived material "
                 "(columns), as the paper's table; each cell is **ours / paper**. TV: total-variation distance "
                 f"between our row and the paper's (our rows from {cfg.confusion_stats_trials} trials per material).\n")
        from hapjax.studies.confusion import paper_confusion
        paper = (paper_confusion(1), paper_confusion(5))
        for j, k in enumerate((0, 4)):
            r, rs = conf[f"table_k{k}"], conf[f"stats_k{k}"]
            ours = np.asarray(r["counts"])
            L.append(f"### k = {k} ({1 if k == 0 else 5} sample{'s' if k else ''})\n")
            L.append("| true \\ perceived | " + " | ".join(f"M{i + 1}" for i in range(10)) + " | TV | recognition (ours / paper) |")
            L.append("|---" * 13 + "|")
            for i in range(10):
                cells = " | ".join(f"{ours[i, c]}/{paper[j][i, c]}" for c in range(10))
                L.append(f"| M{i + 1} {MATERIAL_NAMES[i]} | {cells} | {_f(rs['row_tv'][i], 3)} | "
                         f"{_pct(rs['per_material'][i])} / {_pct(paper[j][i, i] / 400)} |")
            L.append(f"\nMean row TV {_f(rs['mean_tv'], 3)}; average recognition {_pct(rs['recognition'])} "
                     f"(paper {_pct(conf['paper'][f'k{k}']['recognition'])}).\n")
            L.append(f"![Table I k={k}](figures/table1_k{k}.png)\n")

    # ---------------------------------------------------------------- noise
    noise = results.get("noise")
    if noise:
        L.append("## Noise-level study (the paper's Fig. 6; its values are lost)\n")
        L.append(f"Average recognition over the 10 materials, {noise['trials_per_material']} trials per material, "
                 "with Wilson 95 % intervals. The paper states only the trend: recognition falls with λ and five "
                 "samples attenuate the fall.\n")
        L.append("| λ | 1 sample | 5 samples |")
        L.append("|---|---|---|")
        by = {(r["noise"], r["samples"]): r for r in noise["rows"]}
        for lam in noise["levels"]:
            a, b = by[(lam, 1)], by[(lam, 5)]
            L.append(f"| {lam} | {_pct(a['recognition'])} [{_pct(a['ci'][0])}, {_pct(a['ci'][1])}] | "
                     f"{_pct(b['recognition'])} [{_pct(b['ci'][0])}, {_pct(b['ci'][1])}] |")
        L.append("\n![Fig. 6](figures/fig6_noise.png)\n")

    # ---------------------------------------------------------------- Table II
    if expl:
        L.append("## Table II: discontinuity following (λ = 0)\n")
        L.append(f"First {cfg.table2_trials} trials of the default reading (`{fill}`) in the paper's layout, "
                 "ours beside the paper's (Γ in cm; Γ/l in cm per touch). The paper's μ/σ rows are as printed "
                 "(its Γ/l column is rounded to 0.1; Scenario I trial 8 prints 0.4 for 0.04).\n")
        L.append("| trial | " + " | ".join(f"{n}: l | {n}: Γ | {n}: Γ/l" for n in ("I", "II", "III")) + " |")
        L.append("|---" * 10 + "|")
        rows = {n: expl[f"{fill}/{n}"]["table2"] for n in ("I", "II", "III") if f"{fill}/{n}" in expl}
        for i in range(len(rows["I"])):
            cells = []
            for n in ("I", "II", "III"):
                r = rows[n][i]
                pl, pg, pr = r.get("paper_l", ""), r.get("paper_gamma", ""), r.get("paper_gamma_per_l", "")
                cells += [f"{r['l']} ({pl})", f"{r['gamma']} ({pg})", f"{r['gamma_per_l']} ({pr})"]
            L.append(f"| {rows['I'][i]['row']} | " + " | ".join(cells) + " |")
        L.append("\nEach cell: ours (paper).\n")
        L.append(f"### Both readings of unvisited voxels, {cfg.explore_trials} trials per scenario\n")
        L.append("| scenario | reading | Γ/l μ ± σ (cm) | 95 % CI of μ | l μ ± σ | Γ μ | covered | paper Γ/l | paper l |")
        L.append("|---|---|---|---|---|---|---|---|---|")
        for n in ("I", "II", "III"):
            for f_ in ("nearest", "prior"):
                e = expl.get(f"{f_}/{n}")
                if not e:
                    continue
                s, p = e["summary"], e["paper"]
                g = s["gamma_per_l"]
                L.append(f"| {n} | {f_} | {_f(g['mean'], 3)} ± {_f(g['std'], 3)} | [{_f(g['ci95'][0], 3)}, "
                         f"{_f(g['ci95'][1], 3)}] | {_f(s['l']['mean'], 1)} ± {_f(s['l']['std'], 1)} | "
                         f"{_f(s['gamma']['mean'], 1)} | {_pct(s['covered_rate'])} | {p['gamma_per_l']} | {p['l']} |")
        L.append("")
        gn = [expl[f"nearest/{n}"]["summary"]["gamma_per_l"]["mean"] for n in ("I", "II", "III") if f"nearest/{n}" in expl]
        gp = [expl[f"prior/{n}"]["summary"]["gamma_per_l"]["mean"] for n in ("I", "II", "III") if f"prior/{n}" in expl]
        if gn and gp:
            L.append("### Which reading is the default, and why\n")
            L.append(f"The default is **`{fill}`**. Measured here: mean Γ/l over the three scenarios is "
                     f"{_f(np.mean(gn), 3)} cm with `nearest` (max {_f(max(gn), 3)}) and {_f(np.mean(gp), 3)} cm "
                     f"with `prior` (max {_f(max(gp), 3)}). The paper claims Γ/l < 1 cm in every scenario; "
                     f"`nearest` {'meets' if max(gn) < 1 else 'does not meet'} it and `prior` "
                     f"{'meets' if max(gp) < 1 else 'does not meet'} it. Under `prior` an unvisited voxel "
                     "has Ω = 0.5, so the frontier between touched and untouched voxels is as salient as the "
                     "true edge and the path spreads along the frontier.\n")
        L.append("![Fig. 7 nearest](figures/fig7_scenarios_nearest.png) ![Fig. 7 prior](figures/fig7_scenarios_prior.png)\n")

    L += _why_l_section(results.get("ladder"), out_dir)
    from hapjax.io.report_fit import fit_section

    L += fit_section(out_dir)

    L.append("## Model figures\n")
    L.append("![Fig. 8](figures/fig8_model.png)\n")
    anim = results.get("animation", {})
    if anim.get("files"):
        L.append("One trial per scenario, touch by touch (perceived material, S, U, I and the score):\n")
        for fn in anim["files"]:
            L.append(f"![{fn}](figures/{fn})")
        L.append("")

    L.append("## Departures from the paper's text\n")
    L.append("| what hapjax does | why | SPEC |")
    L.append("|---|---|---|")
    for what, why, lines in DEPARTURES:
        L.append(f"| {what} | {why} | " + (f"[{lines}]({link}#{lines})" if link else lines) + " |")
    L.append("")
    L.append("## Configuration of this run\n")
    L.append("```")
    for k, v in asdict(cfg).items():
        L.append(f"{k}: {v}")
    L.append("```")
    L.append("\nData behind every table and figure: `data/*.json`, `confusion/`, `noise/`, `explore/`; "
             "run provenance: `provenance.json`.\n")
    return "\n".join(L) + "\n"
