"""Readings and policies beside the paper: l against Γ/l per scenario, and the ladder's S map."""

from __future__ import annotations

import csv
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def setting_label(row: dict) -> str:
    """`reading` (with σ for the decaying ones), or the policy's name for a baseline policy."""
    reading = row.get("reading", row.get("fill", "nearest")).rpartition(":")[2] or "nearest"
    policy = row.get("policy", "pi_tar")
    if policy != "pi_tar":
        return policy
    if reading in ("nearest-decay", "decay-omega") and row.get("u_sigma"):
        return f"{reading} σ={float(row['u_sigma']):g}"
    return reading


def plot_against_paper(results_csv, path) -> Path:
    """One panel per scenario: each setting's mean l and Γ/l (95 % intervals), the paper's ten
    trials of Table II as grey points, so that where each reading sits relative to the paper
    can be seen at a glance."""
    from hapjax.studies.simulate import paper_table2

    rows = list(csv.DictReader(open(results_csv)))
    scen = list(dict.fromkeys(r["scenario"] for r in rows))
    paper = paper_table2()
    fig, axes = plt.subplots(1, len(scen), figsize=(5.2 * len(scen), 4.6), squeeze=False)
    labels = list(dict.fromkeys(setting_label(r) for r in rows))
    cmap = plt.get_cmap("tab20")
    colour = {lab: cmap(i % 20) for i, lab in enumerate(labels)}
    for ax, sc in zip(axes[0], scen):
        if sc in paper:
            p = paper[sc]
            ax.scatter(p["l"], p["gamma_per_l"], s=22, c="0.55", marker="o", zorder=1, label="paper (10 trials)")
        for r in (r for r in rows if r["scenario"] == sc):
            lab = setting_label(r)
            x, y = float(r["l_mean"]), float(r["gamma_per_l_mean"])
            xe = [[x - float(r["l_lo"] or x)], [float(r["l_hi"] or x) - x]]
            ye = [[y - float(r["gamma_per_l_lo"] or y)], [float(r["gamma_per_l_hi"] or y) - y]]
            ax.errorbar(x, y, xerr=xe, yerr=ye, fmt="s", ms=5, color=colour[lab], label=lab, zorder=2)
        ax.set_xlabel("l (touches)")
        ax.set_ylabel("Γ/l (cm)")
        ax.set_yscale("symlog", linthresh=0.05)
        ax.set_xlim(0, max(105.0, ax.get_xlim()[1]))     # l's whole range, from 0 to past the horizon
        ax.set_ylim(bottom=0)
        ax.set_title(f"Scenario {sc}", fontsize=10)
        ax.grid(True, alpha=0.3)
    seen = {}
    for ax in axes[0]:          # every setting once, whichever scenario it appears in
        for h, lab in zip(*ax.get_legend_handles_labels()):
            seen.setdefault(lab, h)
    fig.legend(list(seen.values()), list(seen), loc="center right", fontsize=7, frameon=False)
    fig.tight_layout(rect=(0, 0, 0.82, 1))
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return Path(path)


def plot_ladder(S, omega, path_xy, nxt, truth_edge, path, title="") -> Path:
    """The S map after a touch of a `nearest` trial (x-y plane, zoomed on the path), with the path
    so far, the next target and the true discontinuity: the ladder step, when the next target is
    the unvisited voxel just left behind across the edge."""
    X, Y = S.shape
    pts = np.vstack([path_xy, [nxt]])
    x0, x1 = max(int(pts[:, 0].min()) - 4, 0), min(int(pts[:, 0].max()) + 4, X - 1)
    y0, y1 = max(int(pts[:, 1].min()) - 5, 0), min(int(pts[:, 1].max()) + 5, Y - 1)
    fig, axes = plt.subplots(1, 2, figsize=(8.4, 4.4), sharey=True)
    ext = (x0 - 0.5, x1 + 0.5, y0 - 0.5, y1 + 0.5)
    for ax, m, name, cm, unit in ((axes[0], omega, "perceived Ω (nearest fill)", "coolwarm",
                                   "Ω: 1 surely task material a, 0 surely b"),
                                  (axes[1], S, "saliency S", "viridis", "S: Sobel edge saliency, 0–1")):
        im = ax.imshow(m[x0:x1 + 1, y0:y1 + 1].T, origin="lower", cmap=cm, vmin=0, vmax=1,
                       interpolation="nearest", extent=ext)
        ax.contour(np.arange(x0, x1 + 1), np.arange(y0, y1 + 1), truth_edge[x0:x1 + 1, y0:y1 + 1].T.astype(float),
                   levels=[0.5], colors="w", linewidths=1.0, linestyles="--")
        ax.plot(path_xy[:, 0], path_xy[:, 1], "-", color="k", lw=0.8)
        ax.plot(path_xy[:, 0], path_xy[:, 1], "o", color="k", ms=3)
        ax.plot([path_xy[-1, 0]], [path_xy[-1, 1]], "o", mfc="none", mec="orange", ms=11, mew=1.8, label="ô (last touch)")
        ax.plot([nxt[0]], [nxt[1]], "*", color="red", ms=14, label="next target")
        ax.set_title(name, fontsize=9)
        ax.set_xlabel("x (cm)")
        ax.set_ylabel("y (cm)")
        fig.colorbar(im, ax=ax, fraction=0.046, label=unit)
    axes[1].plot([], [], "--", color="w", label="true edge")
    leg = axes[1].legend(fontsize=7, loc="upper left", facecolor="0.6")
    leg.get_frame().set_alpha(0.9)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=140)
    plt.close(fig)
    return Path(path)
