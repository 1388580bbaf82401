"""Exploration figures: benchmark paths (paper Fig. 7 d–f) and visit frequencies (Fig. 7 g–i)."""

from __future__ import annotations

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

#: Colours of the task's two materials (a, b) in the benchmark panels.
MATERIAL_COLOURS = ("#7fb3d5", "#c8a165")


def _xy(a):
    """(X, Y, Z) → (X, Y) image (max over z), drawn with x down, y across as in the grid indices."""
    a = np.asarray(a)
    return a.max(axis=2) if a.ndim == 3 else a


def _material_label(scenario, i: int, names) -> str:
    m = int(np.asarray(scenario.task)[i])     # NumPy: indexing a device array compiles
    return f"M{m + 1}" + (f" {names[m]}" if names is not None and m < len(names) else "")


def material_handles(scenario, names=None) -> list:
    """Legend patches of the task's two materials (`names`: the table's material names)."""
    return [Patch(facecolor=MATERIAL_COLOURS[i], edgecolor="none", label=_material_label(scenario, i, names))
            for i in (0, 1)]


def plot_benchmark(ax, scenario, title=None):
    """Ground truth (task material a blue, every other voxel sand) with the benchmark voxels B marked."""
    m = np.asarray(scenario.materials)
    a = int(np.asarray(scenario.task)[0])
    img = (_xy(m == a)).astype(float)
    ax.imshow(img.T, origin="lower", cmap=ListedColormap(MATERIAL_COLOURS[::-1]), vmin=0, vmax=1,
              interpolation="nearest")
    b = _xy(np.asarray(scenario.benchmark))
    bx, by = np.nonzero(b)
    ax.scatter(bx, by, s=6, c="k", marker="s", linewidths=0, label="benchmark B")
    sx, sy = (int(v) for v in np.asarray(scenario.start)[:2])
    ax.scatter([sx], [sy], s=50, marker="*", c="red", label="start $v_0$", zorder=3)
    ax.set_xlabel("x (cm)")
    ax.set_ylabel("y (cm)")
    ax.set_title(title or f"Scenario {scenario.name}: benchmark path")


def plot_visits(ax, scenario, counts, title=None, fig=None, trials=None):
    """Visit frequency over trials (light: visited often), benchmark outlined in cyan."""
    c = _xy(counts).astype(float)
    im = ax.imshow(c.T, origin="lower", cmap="magma", interpolation="nearest")
    b = _xy(np.asarray(scenario.benchmark))
    if min(b.shape) >= 2:
        ax.contour(b.T.astype(float), levels=[0.5], colors="cyan", linewidths=0.6)
    else:   # a contour needs a 2×2 image: outline the benchmark voxels one by one instead
        bx, by = np.nonzero(b)
        ax.scatter(bx, by, s=60, marker="s", facecolors="none", edgecolors="cyan", linewidths=0.8)
    ax.set_xlabel("x (cm)")
    ax.set_ylabel("y (cm)")
    ax.set_title(title or f"Scenario {scenario.name}: visits")
    ax.legend(handles=[Line2D([], [], color="cyan", lw=1, label="benchmark B (outline)")], loc="upper right",
              fontsize=6, framealpha=0.8)
    if fig is not None:
        over = f" over the {trials} trials" if trials else " over all trials"
        fig.colorbar(im, ax=ax, fraction=0.046, pad=0.04, label=f"touches of the voxel{over}")


def plot_path(ax, scenario, path_xyz, l, title=None, names=None):
    """One trial's path over the ground truth, with a legend of every mark and colour."""
    plot_benchmark(ax, scenario, title=title)
    p = np.asarray(path_xyz)[: int(l)]
    ax.plot(p[:, 0], p[:, 1], "-o", ms=2.5, lw=1, c="crimson", label=f"path ({int(l)} touches)")
    handles, _ = ax.get_legend_handles_labels()
    ax.legend(handles=handles + material_handles(scenario, names), loc="upper center",
              bbox_to_anchor=(0.5, -0.12), ncol=2, fontsize=6, frameon=False)


def figure_scenarios(scenarios, path, counts=None, fill_label="", names=None, trials=None):
    """One column per scenario: benchmark path on top, visit frequency below (if counts).

    Args:
      names: the table's material names, for the legend of the two task materials.
      trials: how many trials `counts` sums (the colour bar's label).
    """
    n = len(scenarios)
    rows = 2 if counts is not None else 1
    fig = Figure(figsize=(3.6 * n, 4.8 * rows))
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, n, squeeze=False)
    for j, sc in enumerate(scenarios):
        plot_benchmark(axes[0, j], sc)
        if counts is not None:
            plot_visits(axes[1, j], sc, counts[j], fig=fig, trials=trials,
                        title=f"{sc.name}: visits {fill_label}".strip())
            axes[1, j].title.set_fontsize(9)
        h, _ = axes[0, j].get_legend_handles_labels()
        axes[0, j].legend(handles=h + material_handles(sc, names), loc="upper right", fontsize=6,
                          framealpha=0.8)
    fig.tight_layout()
    fig.savefig(path, dpi=150)


def figure_path(scenario, path_xyz, l, path, title=None, names=None):
    """One trial's path over the ground truth (`plot_path`), saved at `path`."""
    fig = Figure(figsize=(3.4, 5.6))
    FigureCanvasAgg(fig)
    plot_path(fig.subplots(), scenario, path_xyz, l, title=title, names=names)
    fig.tight_layout()
    fig.savefig(path, dpi=150)
