"""Touch-by-touch animation of one trial: perceived material map, S, U, I and the score.

What the paper's online videos showed. The maps are recomputed from the trial's trace with the
dense reference (`hapjax.studies.replay.replay_maps`), so the animation also shows what the engine maximised.
"""

from __future__ import annotations

import numpy as np

from hapjax.studies.replay import replay_maps  # noqa: F401 - the maps each frame draws


def animate_trial(table, scenario, params, config, path_xyz, e, c, l, out_path, fps=6, max_frames=120):
    """Write a GIF: one frame per touch with the five maps and the path so far."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation, PillowWriter

    l = int(l)
    I, U, Om, S, score, mat = replay_maps(table, scenario, params, config, path_xyz, e, c, l)
    frames = list(range(min(l, max_frames)))
    fig, axes = plt.subplots(1, 5, figsize=(12, 4.6))
    titles = ["perceived material", "saliency S", "uncertainty U", "inhibition I", "log P(O|…) (score)"]
    ims = []
    first = [np.where(mat[0] >= 0, mat[0], np.nan), S[0], U[0], I[0], score[0]]
    ranges = [(0, table.n - 1), (0, 1), (0, 1), (0, 1), (float(np.percentile(score, 5)), float(score.max()))]
    cmaps = ["tab10", "viridis", "viridis", "viridis", "magma"]
    lines = []
    for ax, t, img, (lo, hi), cm in zip(axes, titles, first, ranges, cmaps):
        ims.append(ax.imshow(img[:, :, 0].T, origin="lower", cmap=cm, vmin=lo, vmax=hi, interpolation="nearest"))
        ax.set_title(t, fontsize=9)
        ax.set_xticks([])
        ax.set_yticks([])
        ax.contour(np.asarray(scenario.benchmark)[:, :, 0].T.astype(float), levels=[0.5], colors="w", linewidths=0.4)
        (ln,) = ax.plot([], [], "-", c="red", lw=0.8)
        (pt,) = ax.plot([], [], "o", c="red", ms=3)
        lines.append((ln, pt))
    sup = fig.suptitle("")

    def draw(j):
        imgs = [np.where(mat[j] >= 0, mat[j], np.nan), S[j], U[j], I[j], score[j]]
        for im, img in zip(ims, imgs):
            im.set_data(img[:, :, 0].T)
        p = np.asarray(path_xyz)[: j + 1]
        for ln, pt in lines:
            ln.set_data(p[:, 0], p[:, 1])
            pt.set_data([p[-1, 0]], [p[-1, 1]])
        sup.set_text(f"Scenario {scenario.name} ({config.reading}): touch {j + 1}/{l}")
        return ims

    fig.tight_layout(rect=(0, 0, 1, 0.93))
    anim = FuncAnimation(fig, draw, frames=frames, blit=False)
    anim.save(out_path, writer=PillowWriter(fps=fps), dpi=72)
    plt.close(fig)
