"""Exploration figures: benchmark paths (paper Fig. 7 d–f) and visit frequencies (Fig. 7 g–i)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import ListedColormap  # noqa: E402


def _xy(a):
    """(X, Y, Z) → (X, Y) image (max over z), drawn with x down, y across as in the grid indices."""
    a = np.asarray(a)
    return a.max(axis=2) if a.ndim == 3 else a


def plot_benchmark(ax, scenario, title=None):
    """Ground truth (task material a light, b dark) with the benchmark voxels B marked."""
    m = np.asarray(scenario.materials)
    a = int(scenario.task[0])
    img = (_xy(m == a)).astype(float)
    ax.imshow(img.T, origin="lower", cmap=ListedColormap(["#c8a165", "#7fb3d5"]), vmin=0, vmax=1,
              interpolation="nearest")
    b = _xy(np.asarray(scenario.benchmark))
    bx, by = np.nonzero(b)
    ax.scatter(bx, by, s=6, c="k", marker="s", linewidths=0, label="benchmark B")
    sx, sy = int(scenario.start[0]), int(scenario.start[1])
    ax.scatter([sx], [sy], s=50, marker="*", c="red", label="start $v_0$", zorder=3)
    ax.set_xlabel("x (cm)")
    ax.set_ylabel("y (cm)")
    ax.set_title(title or f"Scenario {scenario.name}: benchmark path")


def plot_visits(ax, scenario, counts, title=None, fig=None):
    """Visit frequency over trials (light: visited often), benchmark outlined."""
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
    if fig is not None:
        fig.colorbar(im, ax=ax, fraction=0.046, pad=0.04, label="touches")


def plot_path(ax, scenario, path_xyz, l, title=None):
    """One trial's path over the ground truth."""
    plot_benchmark(ax, scenario, title=title)
    p = np.asarray(path_xyz)[: int(l)]
    ax.plot(p[:, 0], p[:, 1], "-o", ms=2.5, lw=1, c="crimson", label="path")


def figure_scenarios(scenarios, path, counts=None, fill_label=""):
    """One column per scenario: benchmark path on top, visit frequency below (if counts)."""
    n = len(scenarios)
    rows = 2 if counts is not None else 1
    fig, axes = plt.subplots(rows, n, figsize=(3.6 * n, 4.8 * rows), squeeze=False)
    for j, sc in enumerate(scenarios):
        plot_benchmark(axes[0, j], sc)
        if counts is not None:
            plot_visits(axes[1, j], sc, counts[j], fig=fig,
                        title=f"{sc.name}: visits {fill_label}".strip())
            axes[1, j].title.set_fontsize(9)
    axes[0, 0].legend(loc="upper right", fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=150)
    plt.close(fig)
