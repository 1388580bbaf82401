"""Sweep figures: a line plot with 95 % intervals for one swept number, a heatmap for two.

Swept numbers are the traced parameters given more than one value; scenarios and static choices
(fill, tie, samples) with more than one value become one line each (line plot) or one panel each
(heatmap). With no swept number, the first swept choice is the x axis.
"""

from __future__ import annotations

import itertools
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from hapjax.model.settings import PARAMS  # noqa: E402

LABELS = {"noise": "λ (noise)", "alpha": "α", "beta": "β", "beta_I_a": "P(I|O) a",
          "beta_I_b": "P(I|O) b", "beta_U_a": "P(U|O) a", "beta_U_b": "P(U|O) b",
          "beta_S_a": "P(S|O,T) a", "beta_S_b": "P(S|O,T) b", "stop_coverage": "stop coverage",
          "max_touches": "max touches", "samples": "samples"}
METRICS = {"explore": [("gamma_per_l", "Γ/l (cm)"), ("l", "l (touches)"),
                       ("covered", "covered rate")],
           "confusion": [("rate", "recognition rate")]}
_PNG = {"Software": "hapjax"}   # fixed metadata: the figure bytes depend on the data only
#: What each metric is, for the caption under a sweep's figure (the README's glossary says the same).
GLOSSARY = {"explore": "Γ/l: mean distance of a touch from the benchmark path (the voxels on the edge), cm; "
                       "l: touches per trial (at most max touches); covered rate: the fraction of trials that "
                       "stopped with the edge covered (stop coverage of its voxels within 1 voxel of a touch)",
            "confusion": "recognition rate: the fraction of trials whose decision is the true material, "
                         "over all materials"}


def _natural_ylim(ax, metric: str, plan) -> None:
    """Show a metric's natural range: rates 0–1, l 0–its horizon, Γ/l from 0 (honest axes: a
    difference of 0.15 touch never fills the panel)."""
    if metric in ("covered", "rate"):
        ax.set_ylim(-0.02, 1.02)
    elif metric == "l":
        ax.set_ylim(0, 1.04 * max(plan.horizon, ax.get_ylim()[1]))
    else:
        ax.set_ylim(0, max(ax.get_ylim()[1], 1e-9))


def _stat(row: dict, metric: str):
    if metric in ("covered",):
        return row["covered_rate"], row["covered_lo"], row["covered_hi"]
    if metric == "rate":
        return row["rate"], row["rate_lo"], row["rate_hi"]
    return row[f"{metric}_mean"], row[f"{metric}_lo"], row[f"{metric}_hi"]


def _trials(plan) -> str:
    per = " per material" if plan.spec.study == "confusion" else " per setting"
    return f"{plan.spec.trials} trials{per}"


def _num(x):
    return np.nan if x is None else float(x)


def split_dims(plan) -> tuple[list[str], list[str]]:
    """(swept numbers, series dims) of a plan, in product order."""
    numeric, series = [], []
    if plan.spec.study == "explore" and len(plan.scenario_names) > 1:
        series.append("scenario")
    for name, vals in plan.spec.axes:
        if len(vals) < 2:
            continue
        p = PARAMS[name]
        (numeric if p.traced and p.kind != "choice" else series).append(name)
    return numeric, series


def _series_label(key: tuple, names: list[str]) -> str:
    return ", ".join(f"{n}={v}" for n, v in zip(names, key)) if names else ""


def plot_sweep(plan, rows: list[dict], out: Path) -> Path | None:
    """Draw the sweep's figure into `out` (line.png or heatmap.png); None when nothing to draw."""
    if plan.spec.design is not None:
        return None             # design points are scattered: no line or grid to draw
    numeric, series = split_dims(plan)
    if len(numeric) == 0 and series:
        return _line(plan, rows, series[0], series[1:], out, categorical=True)
    if len(numeric) == 1:
        return _line(plan, rows, numeric[0], series, out, categorical=False)
    if len(numeric) == 2:
        return _heatmap(plan, rows, numeric[0], numeric[1], series, out)
    return None


def _caption(fig, plan) -> None:
    import textwrap

    text = "\n".join(textwrap.wrap(GLOSSARY[plan.spec.study], int(fig.get_figwidth() * 16)))
    fig.supxlabel(text, fontsize=6.5, ha="center")


def _groups(rows, names):
    out: dict = {}
    for r in rows:
        out.setdefault(tuple(r[n] for n in names), []).append(r)
    return out


def _line(plan, rows, x, series, out, categorical: bool) -> Path:
    metrics = METRICS[plan.spec.study]
    fig, axes = plt.subplots(1, len(metrics), figsize=(4.2 * len(metrics), 3.4), squeeze=False,
                             layout="constrained")
    xs_all = list(dict.fromkeys(r[x] for r in rows))
    for key, grp in _groups(rows, series).items():
        label = _series_label(key, series) or None
        xv = [xs_all.index(r[x]) if categorical else float(r[x]) for r in grp]
        for ax, (m, ylabel) in zip(axes[0], metrics):
            mean, lo, hi = (np.array([_num(_stat(r, m)[k]) for r in grp]) for k in range(3))
            (line,) = ax.plot(xv, mean, marker="o", ms=3, lw=1.2, label=label)
            if np.isfinite(lo).any():
                ax.fill_between(xv, lo, hi, color=line.get_color(), alpha=0.2, lw=0)
            ax.set_ylabel(ylabel)
    for ax, (m, _) in zip(axes[0], metrics):
        _natural_ylim(ax, m, plan)
    for ax in axes[0]:
        ax.set_xlabel(LABELS.get(x, x))
        if categorical:
            ax.set_xticks(range(len(xs_all)), [str(v) for v in xs_all])
        ax.grid(alpha=0.3)
    if series:
        axes[0][-1].legend(fontsize=7, frameon=False, loc="center left", bbox_to_anchor=(1.02, 0.5))
    fig.suptitle(f"{plan.spec.study}: mean with 95 % interval, {_trials(plan)}", fontsize=9)
    _caption(fig, plan)
    path = Path(out) / "line.png"
    fig.savefig(path, dpi=110, metadata=_PNG)
    plt.close(fig)
    return path


def _heatmap(plan, rows, y, x, series, out) -> Path:
    m, label = METRICS[plan.spec.study][0]
    groups = _groups(rows, series)
    n = len(groups)
    cols = min(n, 3)
    nrows = -(-n // cols)
    fig, axes = plt.subplots(nrows, cols, figsize=(4.2 * cols, 3.6 * nrows), squeeze=False,
                             layout="constrained")
    xs = list(dict.fromkeys(r[x] for r in rows))
    ys = list(dict.fromkeys(r[y] for r in rows))
    vals = [_num(_stat(r, m)[0]) for r in rows]
    finite = [v for v in vals if np.isfinite(v)]
    vmin, vmax = (min(finite), max(finite)) if finite else (0.0, 1.0)
    im = None
    for ax, (key, grp) in zip(axes.flat, groups.items()):
        grid = np.full((len(ys), len(xs)), np.nan)
        for r in grp:
            grid[ys.index(r[y]), xs.index(r[x])] = _num(_stat(r, m)[0])
        im = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis", vmin=vmin, vmax=vmax)
        ax.set_xticks(range(len(xs)), [f"{v:g}" for v in xs], fontsize=7)
        ax.set_yticks(range(len(ys)), [f"{v:g}" for v in ys], fontsize=7)
        ax.set_xlabel(LABELS.get(x, x))
        if ax in axes[:, 0]:
            ax.set_ylabel(LABELS.get(y, y))
        ax.set_title(_series_label(key, series) or label, fontsize=8)
        if len(xs) * len(ys) <= 100:
            for (i, j) in itertools.product(range(len(ys)), range(len(xs))):
                if np.isfinite(grid[i, j]):
                    ax.text(j, i, f"{grid[i, j]:.3g}", ha="center", va="center", fontsize=6,
                            color="w" if grid[i, j] < (vmin + vmax) / 2 else "k")
    for ax in list(axes.flat)[n:]:
        ax.axis("off")
    fig.colorbar(im, ax=axes, shrink=0.8, label=label)
    fig.suptitle(f"{plan.spec.study}: mean {label}, {_trials(plan)}", fontsize=9)
    _caption(fig, plan)
    path = Path(out) / "heatmap.png"
    fig.savefig(path, dpi=110, metadata=_PNG)
    plt.close(fig)
    return path
