"""The figures and the report of the studies, handed to them by the io layer.

The studies compute and write data; they never import `hapjax.io`. Where a study's folder also
holds figures (a sweep's line.png, a sensitivity study's indices.png, reproduce's figures and
REPORT.md), the caller passes `DRAW` (or another object with the same methods, or None for data
only), so that the layers point one way: io → studies → engine → model.

Every method imports matplotlib only when called.
"""

from __future__ import annotations


class Drawer:
    """What the studies may ask to be drawn; each method writes one file at `path` (or into `out`)."""

    # -- sweeps and studies
    def sweep(self, plan, rows, out):
        from hapjax.io.plots.sweep import plot_sweep

        return plot_sweep(plan, rows, out)

    def sensitivity(self, m, rows, path, title=""):
        from hapjax.io.plots.sensitivity import plot_indices

        return plot_indices(m, rows, path, title=title)

    def fit_region(self, runs, scenarios, path):
        from hapjax.io.plots.fit import plot_region

        return plot_region(runs, scenarios, path)

    def fit_region_per_scenario(self, runs, scenarios, out):
        from hapjax.io.plots.fit import plot_region_per_scenario

        return plot_region_per_scenario(runs, scenarios, out)

    def fit_convergence(self, histories, path):
        from hapjax.io.plots.fit import plot_convergence

        return plot_convergence(histories, path)

    def readings_vs_paper(self, results_csv, path):
        from hapjax.io.plots.readings import plot_against_paper

        return plot_against_paper(results_csv, path)

    # -- reproduce
    def gaussians(self, table, path):
        from hapjax.io.plots.perception import plot_gaussians

        return plot_gaussians(table, path=path)

    def confusion_pair(self, ours, paper, title, path, names=None):
        from hapjax.io.plots.perception import plot_confusion_pair

        return plot_confusion_pair(ours, paper, title, path=path, names=names)

    def noise_bars(self, counts, noises, samples, trials, path):
        from hapjax.io.plots.perception import plot_noise_bars

        return plot_noise_bars(counts, noises, samples, trials, path=path)

    def scenarios(self, scenarios, path, counts=None, fill_label="", names=None, trials=None):
        from hapjax.io.plots.explore import figure_scenarios

        figure_scenarios(scenarios, path, counts=counts, fill_label=fill_label, names=names, trials=trials)

    def model(self, params, path):
        from hapjax.io.plots.model import plot_model

        return plot_model(params, path)

    def ladder(self, S, omega, path_xy, nxt, truth_edge, path, title=""):
        from hapjax.io.plots.readings import plot_ladder

        return plot_ladder(S, omega, path_xy, nxt, truth_edge, path, title=title)

    def animation(self, table, scenario, params, config, path_xyz, e, c, l, path):
        from hapjax.io.animate import animate_trial

        return animate_trial(table, scenario, params, config, path_xyz, e, c, l, path)

    def report(self, cfg, results, out) -> str:
        """REPORT.md's text."""
        from hapjax.io import report

        return report.render(cfg, results, out)


#: The drawer the CLI and the top-level API hand to the studies.
DRAW = Drawer()
