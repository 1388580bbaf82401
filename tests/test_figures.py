"""Every figure hapjax writes reads alone: its panels have labelled axes, its colour bars say what
they count, and the figures whose marks and colours need a key have a legend that names each.

The figures are caught as matplotlib Figure objects at `savefig`, drawn from small synthetic
inputs (no simulation), and inspected before they are written.
"""

import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")
from matplotlib.figure import Figure  # noqa: E402

from hapjax.model.materials import default_table  # noqa: E402
from hapjax.model.params import ExploreParams  # noqa: E402
from hapjax.model.scenarios import load_scenario  # noqa: E402


@pytest.fixture
def saved(monkeypatch):
    """The figures saved while the test runs: a list of (path, Figure)."""
    got = []
    real = Figure.savefig

    def spy(self, fname, *a, **kw):
        got.append((str(fname), self))
        return real(self, fname, *a, **kw)

    monkeypatch.setattr(Figure, "savefig", spy)
    return got


def _colorbars(fig):
    return [ax for ax in fig.axes if getattr(ax, "_colorbar", None) is not None]


def assert_readable(fig):
    """Every visible data panel has an x and a y label; every colour bar has a label."""
    cbars = _colorbars(fig)
    for ax in fig.axes:
        if not ax.axison:
            continue
        if ax in cbars:
            assert ax._colorbar.ax.get_ylabel() or ax._colorbar.ax.get_xlabel(), "colour bar without a label"
            continue
        assert ax.get_xlabel().strip() and ax.get_ylabel().strip(), f"unlabelled axes: {ax.get_title()!r}"


def _legend_texts(ax):
    leg = ax.get_legend()
    assert leg is not None, f"no legend on {ax.get_title()!r}"
    return [t.get_text() for t in leg.get_texts()]


@pytest.fixture(scope="module")
def scenario():
    return load_scenario("II", default_table())


def test_path_trial0_has_a_legend_of_every_mark(saved, scenario, tmp_path):
    from hapjax.io.plots.explore import figure_path

    table = default_table()
    path = np.argwhere(np.asarray(scenario.benchmark))[:12]
    figure_path(scenario, path, len(path), tmp_path / "path_trial0.png", names=table.names)
    (_, f), = saved
    assert_readable(f)
    texts = " | ".join(_legend_texts(f.axes[0]))
    a, b = (int(m) for m in scenario.task)
    for want in ("path", "benchmark B", "start", f"M{a + 1} {table.names[a]}", f"M{b + 1} {table.names[b]}"):
        assert want in texts, (want, texts)


def test_scenario_png_explains_its_outline_and_colour_bar(saved, scenario, tmp_path):
    from hapjax.io.plots.explore import figure_scenarios

    counts = np.zeros(scenario.shape, np.int64)
    counts[np.asarray(scenario.benchmark)] = 7
    figure_scenarios([scenario], tmp_path / "scenario.png", counts=[counts], names=default_table().names, trials=7)
    (_, f), = saved
    assert_readable(f)
    top, visits = f.axes[0], f.axes[1]
    assert any("M" in t for t in _legend_texts(top))
    assert any("cyan" in str(h.get_color()) or "outline" in t
               for h, t in zip(visits.get_legend().legend_handles, _legend_texts(visits)))
    (cb,) = _colorbars(f)
    assert "7 trials" in cb._colorbar.ax.get_ylabel()


def test_sweep_figures_have_natural_ranges_and_a_caption(saved, tmp_path):
    from hapjax.io.plots.sweep import plot_sweep
    from hapjax.studies.sweep import make_spec, plan_sweep

    spec = make_spec("explore", 4, [("noise", "0,0.5,1"), ("max_touches", "100")], scenarios=["II"])
    plan = plan_sweep(spec, n_devices=1)
    rows = [dict(s, gamma_per_l_mean=0.1, gamma_per_l_lo=0.05, gamma_per_l_hi=0.2, l_mean=99.9,
                 l_lo=99.825, l_hi=100.0, covered_rate=0.5, covered_lo=0.2, covered_hi=0.8)
            for s in ({"noise": v, "max_touches": 100, "scenario": 0} for v in (0.0, 0.5, 1.0))]
    plot_sweep(plan, rows, tmp_path)
    (_, f), = saved
    assert_readable(f)
    by = {ax.get_ylabel(): ax for ax in f.axes}
    assert by["l (touches)"].get_ylim()[0] <= 0 and by["l (touches)"].get_ylim()[1] >= 100
    lo, hi = by["covered rate"].get_ylim()
    assert lo <= 0 and hi >= 1
    assert "covered rate:" in f._supxlabel.get_text()       # the metrics defined under the figure

    saved.clear()
    spec = make_spec("explore", 4, [("noise", "0,1"), ("beta", "4.5,9")], scenarios=["II"])
    plan = plan_sweep(spec, n_devices=1)
    rows = [dict(noise=n, beta=b, scenario=0, gamma_per_l_mean=0.1 * i, gamma_per_l_lo=0, gamma_per_l_hi=1)
            for i, (n, b) in enumerate([(0.0, 4.5), (0.0, 9.0), (1.0, 4.5), (1.0, 9.0)])]
    plot_sweep(plan, rows, tmp_path)
    (_, f), = saved
    assert_readable(f)


def test_perception_and_model_figures_are_labelled(saved, tmp_path):
    from hapjax.io.plots.model import plot_model
    from hapjax.io.plots.perception import plot_confusion_pair, plot_gaussians, plot_noise_bars
    from hapjax.studies.confusion import paper_confusion

    table = default_table()
    paper = paper_confusion(1)
    plot_confusion_pair(paper, paper, "t", tmp_path / "c.png", names=table.names)
    plot_gaussians(table, tmp_path / "g.png")
    counts = np.stack([np.stack([paper, paper])] * 2)
    plot_noise_bars(counts, (0.25, 0.5), (1, 5), 400, path=tmp_path / "n.png")
    plot_model(ExploreParams(), tmp_path / "m.png")
    assert len(saved) == 4
    for _, f in saved:
        assert_readable(f)


def test_study_figures_are_labelled(saved, tmp_path):
    """The readings study's l-against-Γ/l panels, a sensitivity study's indices and the ladder."""
    from types import SimpleNamespace

    from hapjax.io.plots.readings import plot_against_paper, plot_ladder
    from hapjax.io.plots.sensitivity import plot_indices

    csv_path = tmp_path / "results.csv"
    csv_path.write_text("setting,scenario,reading,policy,trials,l_mean,l_lo,l_hi,gamma_per_l_mean,gamma_per_l_lo,"
                        "gamma_per_l_hi\n0,I,nearest,pi_tar,5,50,45,55,0.1,0.05,0.2\n"
                        "1,II,prior,pi_tar,5,99,98,100,1.5,1.0,2.0\n")
    plot_against_paper(csv_path, tmp_path / "r.png")
    m = SimpleNamespace(names=("alpha", "beta"), method="sobol")
    rows = [["I", "gamma_per_l", n, 0.2, 0.05, 0.4, 0.1] for n in m.names]
    plot_indices(m, rows, tmp_path / "i.png")
    S = np.random.default_rng(0).uniform(size=(12, 12))
    edge = np.zeros((12, 12), bool)
    edge[:, 6:] = True
    plot_ladder(S, S, np.array([[5, 5], [6, 5], [6, 6]]), np.array([5, 6]), edge, tmp_path / "l.png", title="t")
    assert len(saved) == 3
    for _, f in saved:
        assert_readable(f)
    r, _, ladder = (f for _, f in saved)
    for ax in r.axes:
        assert ax.get_xlim()[0] <= 0 and ax.get_xlim()[1] >= 100      # l's whole range
    assert {"ô (last touch)", "next target", "true edge"} <= set(_legend_texts(ladder.axes[1]))
    assert {"nearest", "prior"} <= {t.get_text() for t in r.legends[0].get_texts()}   # settings of every panel
