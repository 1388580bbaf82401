"""Figures of the perception study: confusion tables beside the paper's (Table I), recognition
per noise level (the paper's lost Fig. 6) and the learned Gaussians (Fig. 5 analogue).

Matplotlib's object API with the Agg canvas (no pyplot, no global backend switch), so the
module imports without a display and a report generator can call it from anywhere. Every
function returns the `Figure` and saves it when `path` is given. Inputs are NumPy arrays.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

#: Line styles and hatches that stay distinct in grey-scale print.
_STYLES = ("-", "--", "-.", ":")
_HATCHES = ("", "///", "...", "xx", "\\\\", "++")
_GREYS = ("0.35", "0.75", "0.55", "0.9", "0.2", "0.65")


def _save(fig: Figure, path) -> Figure:
    FigureCanvasAgg(fig)
    if path is not None:
        fig.savefig(Path(path), dpi=150)
    return fig


def _heatmap(ax, counts: np.ndarray, title: str, names=None):
    c = np.asarray(counts, np.int64)
    n = c.shape[0]
    freq = c / np.maximum(c.sum(1, keepdims=True), 1)
    im = ax.imshow(freq, cmap="Greys", vmin=0.0, vmax=1.0, interpolation="nearest")
    big = c.max() >= 1000
    for i in range(n):
        for j in range(n):
            v = int(c[i, j])
            colour = "white" if freq[i, j] > 0.55 else ("0.55" if v == 0 else "black")
            ax.text(j, i, str(v), ha="center", va="center", color=colour, in_layout=False,  # inside the axes
                    fontsize=6 if big else 7, fontweight="bold" if i == j else "normal")
    labels = [f"M{k + 1}" for k in range(n)]
    ax.set_xticks(range(n), labels, fontsize=7)
    ylab = [f"M{k + 1} {names[k]}" for k in range(n)] if names is not None else labels
    ax.set_yticks(range(n), ylab, fontsize=7)
    ax.set_xlabel("perceived")
    ax.set_ylabel("true")
    rate = np.trace(c) / c.sum()
    ax.set_title(f"{title}\n{c.sum(1).max()} trials/row, recognition {100 * rate:.2f} %", fontsize=9)
    ax.tick_params(length=0)
    return im


def plot_confusion_pair(ours, paper, title: str, path=None, names=None) -> Figure:
    """Our confusion table beside the paper's: heatmaps of row frequencies, counts in the cells.

    Args:
      ours: (N, N) counts, rows true, columns perceived.
      paper: (N, N) counts of the paper's table, or None (then only ours is drawn).
      title: what the table is, e.g. "λ=0.5, 1 sample (k=0)".
      path: where to save the PNG (None: don't save).
      names: optional N material names for the row labels.

    Returns:
      the matplotlib Figure.
    """
    ours = np.asarray(ours)
    panels = 1 if paper is None else 2
    fig = Figure(figsize=(5.6 * panels + 0.8, 5.4), layout="constrained")
    axes = fig.subplots(1, panels, squeeze=False)[0]
    im = _heatmap(axes[0], ours, f"hapjax: {title}", names)
    if paper is not None:
        paper = np.asarray(paper)
        _heatmap(axes[1], paper, "paper, Table I", names)
        tv = 0.5 * np.abs(ours / ours.sum(1, keepdims=True) - paper / paper.sum(1, keepdims=True)).sum(1)
        fig.suptitle(f"mean row total-variation distance to the paper: {tv.mean():.3f} "
                     f"(max {tv.max():.3f}, M{int(tv.argmax()) + 1})", fontsize=9)
    fig.colorbar(im, ax=list(axes), shrink=0.8, label="row frequency")
    return _save(fig, path)


def plot_noise_bars(counts, noises, samples, trials=None, path=None, title=None) -> Figure:
    """Average recognition per noise level λ, one bar per sample count, 95 % Wilson error bars.

    The analogue of the paper's lost bar figure (fig:bars_classification_performance_v0). Where
    λ = 0.5 is among the levels, the paper's Table I averages (69.6 % after 1 sample, 91.2 %
    after 5) are marked for reference.

    Args:
      counts: (n_noise, n_samples, N, N) confusion counts (`confusion_counts`).
      noises: the n_noise λ values.
      samples: the n_samples sample counts (k + 1).
      trials: trials per material, for the caption (default: read from the counts).
      path: where to save the PNG (None: don't save).
      title: optional title.

    Returns:
      the matplotlib Figure.
    """
    from hapjax.studies.confusion import paper_confusions, wilson_interval

    c = np.asarray(counts, np.int64)
    noises = [float(v) for v in noises]
    samples = [int(s) for s in samples]
    correct = np.trace(c, axis1=-2, axis2=-1)
    total = c.sum((-2, -1))
    rate = correct / total
    lo, hi = wilson_interval(correct, total)
    if trials is None:
        trials = int(c.sum(-1).max())
    fig = Figure(figsize=(max(4.5, 1.3 * len(noises) * len(samples) + 1.5), 4.0), layout="constrained")
    ax = fig.subplots()
    width = 0.8 / len(samples)
    x = np.arange(len(noises))
    for j, s in enumerate(samples):
        xs = x - 0.4 + width * (j + 0.5)
        err = np.stack([rate[:, j] - lo[:, j], hi[:, j] - rate[:, j]]) * 100
        ax.bar(xs, rate[:, j] * 100, width * 0.92, yerr=err, capsize=3,
               color=_GREYS[j % len(_GREYS)], hatch=_HATCHES[j % len(_HATCHES)], edgecolor="black",
               linewidth=0.6, label=f"{s} sample{'s' if s > 1 else ''} (k={s - 1})")
        for xi, r, h in zip(xs, rate[:, j], hi[:, j]):
            ax.text(xi, h * 100 + 1, f"{100 * r:.1f}", ha="center", va="bottom", fontsize=7)
    if 0.5 in noises:
        i = noises.index(0.5)
        paper = {s: np.trace(t) / t.sum() for s, t in paper_confusions().items()}
        first = True
        for j, s in enumerate(samples):
            if s in paper:
                ax.plot(i - 0.4 + width * (j + 0.5), paper[s] * 100, marker="*", markerfacecolor="white",
                        markeredgecolor="black", markersize=11, linestyle="none", label="paper, Table I (λ=0.5)" if first else None)
                first = False
    ax.set_xticks(x, [f"λ = {v:g}" for v in noises])
    ax.set_ylim(0, 119)
    ax.set_ylabel("average recognition (%)")
    ax.set_xlabel("additive noise std, as a fraction of μ")
    ax.set_title(title or f"π_per recognition vs noise ({trials} trials per material, 95 % Wilson)",
                 fontsize=9)
    ax.legend(fontsize=7, loc="upper right", ncol=len(samples) + 1, framealpha=0.95)
    ax.grid(axis="y", color="0.85", linewidth=0.5)
    ax.set_axisbelow(True)
    return _save(fig, path)


def _gauss_panel(ax, mu, sigma, names, feature: str):
    """One feature's N Gaussians. Means spread over decades (a fitted table's are) go on a log
    axis, drawn as x·P(x|M), the density per unit ln x, so each curve's area stays true."""
    mu = np.asarray(mu, np.float64)
    sigma = np.asarray(sigma, np.float64)
    log_axis = bool(np.all(mu > 0)) and mu.max() / mu.min() > 20
    for k in range(len(mu)):
        if log_axis:
            x = np.geomspace(max(mu[k] - 4 * sigma[k], mu[k] / 50), mu[k] + 4 * sigma[k], 600)
        else:
            x = np.linspace(mu[k] - 4 * sigma[k], mu[k] + 4 * sigma[k], 600)
        pdf = np.exp(-0.5 * ((x - mu[k]) / sigma[k]) ** 2) / (sigma[k] * np.sqrt(2 * np.pi))
        y = x * pdf if log_axis else pdf
        line, = ax.plot(x, y, linestyle=_STYLES[(k // 10) % len(_STYLES)], linewidth=1.2,
                        color=f"C{k % 10}", label=f"M{k + 1} {names[k]}")
        top = int(np.argmax(y))
        ax.annotate(f"M{k + 1}", (x[top], y[top]), textcoords="offset points", xytext=(0, 2),
                    ha="center", fontsize=7, color=line.get_color())
    if log_axis:
        ax.set_xscale("log")
        ax.set_ylabel(f"{feature}·P({feature}|M)   (density per unit ln {feature})")
    else:
        ax.set_ylabel(f"P({feature}|M)")
    ax.set_xlabel(feature)
    ax.set_ylim(bottom=0)


def plot_gaussians(table, path=None, title=None) -> Figure:
    """The ten learned Gaussians P(E|M) and P(C|M) (the paper's Fig. 5 a, b analogue).

    Args:
      table: a `hapjax.model.materials.MaterialTable`.
      path: where to save the PNG (None: don't save).
      title: optional title (default names the figure).

    Returns:
      the matplotlib Figure.
    """
    p = table.as_numpy()
    fig = Figure(figsize=(11, 4.2), layout="constrained")
    ax = fig.subplots(1, 2)
    _gauss_panel(ax[0], p["mu_E"], p["sigma_E"], table.names, "E")
    ax[0].set_title("a) texture E", fontsize=9)
    _gauss_panel(ax[1], p["mu_C"], p["sigma_C"], table.names, "C")
    ax[1].set_title("b) compliance C", fontsize=9)
    handles, labels = ax[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside right center", fontsize=7)
    fig.suptitle(title or "π_per: learned Gaussians N(μ(M), σ(M)) of each material (Fig. 5 analogue)",
                 fontsize=10)
    return _save(fig, path)
