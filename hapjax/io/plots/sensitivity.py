"""Global sensitivity figure: indices with their bootstrap intervals, one panel per output.

Sobol': for each parameter, one pair of bars per scenario — total ST (wide, light) and
first-order S1 (narrow, dark, inside it) — with their intervals. Morris: μ* bars with their intervals and σ as dots.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from hapjax.io.plots.sweep import _PNG, LABELS  # noqa: E402

OUTPUT_LABELS = {"gamma_per_l": "mean Γ/l", "gamma": "mean Γ", "l": "mean l",
                 "covered": "coverage rate", "rate": "recognition rate"}


def _num(x):
    return np.nan if x is None or x == "" else float(x)


def plot_indices(m, rows: list, path: Path, title: str = "") -> Path:
    """Draw indices.png from the rows of indices.csv (lists in its column order)."""
    outputs = list(dict.fromkeys(r[1] for r in rows))
    scenarios = list(dict.fromkeys(r[0] for r in rows))
    names = list(m.names)
    x = np.arange(len(names))
    fig, axes = plt.subplots(1, len(outputs), figsize=(max(4.0, 0.6 * len(names)) * len(outputs), 3.8),
                             squeeze=False, constrained_layout=True)
    width = 0.8 / max(1, len(scenarios))
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for ax, out in zip(axes[0], outputs):
        for k, sc in enumerate(scenarios):
            sel = {r[2]: r for r in rows if r[0] == sc and r[1] == out}
            col = colours[k % len(colours)]
            xs = x - 0.4 + width * (k + 0.5)
            lab = f"scenario {sc}" if sc else None
            if m.method == "sobol":
                s1 = np.array([_num(sel[n][3]) for n in names])
                s1c = np.array([_num(sel[n][4]) for n in names])
                st = np.array([_num(sel[n][5]) for n in names])
                stc = np.array([_num(sel[n][6]) for n in names])
                ax.bar(xs, st, width * 0.9, color=col, alpha=0.45, edgecolor=col,
                       label=f"{lab}: ST" if lab else "ST")
                ax.bar(xs, s1, width * 0.4, color=col, edgecolor="black", lw=0.5,
                       label=f"{lab}: S1" if lab else "S1")
                ax.errorbar(xs, st, yerr=stc, fmt="none", ecolor="black", capsize=2, lw=0.8)
                ax.errorbar(xs, s1, yerr=s1c, fmt="none", ecolor="dimgray", capsize=1.5, lw=0.6)
            else:
                mu = np.array([_num(sel[n][4]) for n in names])
                muc = np.array([_num(sel[n][5]) for n in names])
                sg = np.array([_num(sel[n][6]) for n in names])
                ax.bar(xs, mu, width * 0.9, color=col, alpha=0.85, label=f"{lab}: μ*" if lab else "μ*")
                ax.errorbar(xs, mu, yerr=muc, fmt="none", ecolor="black", capsize=2, lw=0.8)
                ax.plot(xs, sg, "o", color="black", ms=3, mfc=col, label=f"{lab}: σ" if lab else "σ")
        if all(r[3] is None or r[3] == "" for r in rows if r[1] == out):
            ax.text(0.5, 0.5, "constant over the sample:\nno indices", ha="center", va="center",
                    transform=ax.transAxes, fontsize=8, color="gray")
        ax.axhline(0, color="gray", lw=0.5)
        ax.set_xticks(x)
        ax.set_xticklabels([LABELS.get(n, n) for n in names], rotation=45, ha="right", fontsize=8)
        ax.set_title(OUTPUT_LABELS.get(out, out), fontsize=10)
        ax.set_xlabel("parameter")
        ax.set_ylabel("Sobol' index" if m.method == "sobol" else "elementary effect")
    axes[0][-1].legend(fontsize=6, ncol=1 if len(scenarios) < 2 else 2, loc="upper right")
    if title:
        fig.suptitle(title, fontsize=9)
    path = Path(path)
    fig.savefig(path, dpi=110, metadata=_PNG)
    plt.close(fig)
    return path
