"""Figures of a Table II fit (`hapjax.studies.fit`): attainable regions and convergence."""

from __future__ import annotations

import collections
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def _colours(labels):
    cmap = plt.get_cmap("tab10")
    return {lab: cmap(i % 10) for i, lab in enumerate(labels)}


def _short(label: str) -> str:
    return label.rpartition(":")[2] or label


def _panel(ax, sc: str, runs: dict, colour: dict) -> None:
    """One scenario: every evaluated configuration of each fit, its best, the paper's trials."""
    from hapjax.studies.simulate import PAPER_MEANS, paper_table2

    for lab, (rows, _best) in runs.items():
        l = np.array([float(r[f"{sc}_l"]) for r in rows])
        g = np.array([float(r[f"{sc}_gamma_per_l"]) for r in rows])
        ax.scatter(l, g, s=10, alpha=0.4, color=colour[lab], lw=0, label=f"{_short(lab)}: evaluated")
    for lab, (_rows, best) in runs.items():    # above every cloud, each star on a white halo
        xy = [float(best[f"{sc}_l"])], [float(best[f"{sc}_gamma_per_l"])]
        ax.scatter(*xy, s=420, marker="*", color="white", lw=0, zorder=5)
        ax.scatter(*xy, s=180, marker="*", color=colour[lab], edgecolor="k", lw=0.9, zorder=6,
                   label=f"{_short(lab)}: best fit")
    p = paper_table2()[sc]
    ax.scatter(p["l"], p["gamma_per_l"], s=30, marker="x", color="k", zorder=7, label="paper, 10 trials")
    ax.scatter([PAPER_MEANS[sc]["l"]], [PAPER_MEANS[sc]["gamma_per_l"]], s=90, marker="P", color="k",
               zorder=7, label="paper, mean")
    ax.set_xlabel("mean l (touches)")
    ax.set_ylabel("mean Γ/l (cm; log above 0.1)")
    ax.set_yscale("symlog", linthresh=0.1, linscale=0.5)
    ax.set_title(f"Scenario {sc}")
    ax.grid(alpha=0.3)


def plot_region(runs: dict, scenarios, path) -> Path:
    """One panel per scenario (`runs`: {label: (history rows, best row)})."""
    colour = _colours(list(runs))
    fig, axes = plt.subplots(1, len(scenarios), figsize=(4.8 * len(scenarios), 4.4), squeeze=False)
    for ax, sc in zip(axes[0], scenarios):
        _panel(ax, sc, runs, colour)
    axes[0][-1].legend(fontsize=7, loc="best")
    fig.suptitle("Every configuration the fit evaluated (mean l, mean Γ/l) beside the paper's Table II")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)


def plot_region_per_scenario(runs: dict, scenarios, out) -> list[Path]:
    """`region_SCENARIO.png` in `out`: the attainable region of each fit's reading."""
    colour = _colours(list(runs))
    paths = []
    for sc in scenarios:
        fig, ax = plt.subplots(figsize=(6.4, 4.8))
        _panel(ax, sc, runs, colour)
        ax.legend(fontsize=7, loc="best", ncol=2)
        ax.set_title(f"Scenario {sc}: every configuration each fit evaluated")
        fig.tight_layout()
        p = Path(out) / f"region_{sc}.png"
        fig.savefig(p, dpi=120)
        plt.close(fig)
        paths.append(p)
    return paths


def restarts_of(rows) -> list[int]:
    """The generations of a fit's history rows where a restart begins: where the number of
    members a generation holds (its run's population) changes."""
    size = collections.Counter(int(r["generation"]) for r in rows)
    gens = sorted(size)
    return [g for a, g in zip(gens, gens[1:]) if size[g] != size[a]]


def plot_convergence(hists: dict, path) -> Path:
    """Best objective so far per generation, one line per fit (`hists`: {label: history rows}); a
    dashed line where a fit restarts (its population, the members per generation, changes)."""
    colour = _colours(list(hists))
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for lab, rows in hists.items():
        gens = sorted({int(r["generation"]) for r in rows})
        per = [min(float(r["objective"]) for r in rows if int(r["generation"]) == g) for g in gens]
        ax.plot(gens, np.minimum.accumulate(per), color=colour[lab], lw=2, label=f"{_short(lab)}: best so far")
        ax.plot(gens, per, color=colour[lab], lw=0.8, ls=":", label=f"{_short(lab)}: best of the generation")
        for i, g in enumerate(restarts_of(rows)):
            ax.axvline(g - 0.5, color=colour[lab], lw=0.8, ls="--",
                       label=f"{_short(lab)}: restart, population ×2" if i == 0 else None)
    ax.set_yscale("log")
    ax.xaxis.set_major_locator(matplotlib.ticker.MaxNLocator(integer=True))
    ax.set_xlabel("generation")
    ax.set_ylabel("objective: Σ z² of the six Table II means")
    ax.set_title("CMA-ES convergence")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)
