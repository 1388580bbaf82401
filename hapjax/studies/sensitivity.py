"""Global sensitivity analysis by SALib: Sobol' (Saltelli sampling) and Morris (elementary effects).

A study sub-study with `method: sobol` or `method: morris` (see `studies/global.yaml`) gives each
varied parameter a range; SALib draws the sample matrix (seeded: `seed` of the sub-study), the
matrix becomes the sweep's design (`design.csv`, one row per sample; the scenarios are the outer
loop as in every sweep), the sweep runs as any other, and SALib's estimators turn each scenario's
column of an output (mean Γ/l, mean l, coverage rate, …) into indices:

- `indices.csv`: Sobol' `scenario,output,parameter,S1,S1_conf,ST,ST_conf`; Morris
  `scenario,output,parameter,mu,mu_star,mu_star_conf,sigma`. `*_conf` is the half-width of
  SALib's bootstrap interval at `confidence` (seeded with `seed`, `resamples` resamples).
- `indices_s2.csv` (Sobol' with `second_order`): `scenario,output,parameter,parameter_2,S2,S2_conf`.
- `indices.png` (`hapjax.io.plots.sensitivity`): the indices with their intervals, one panel per
  output.

An output that is constant over the sample has no indices (its fields are left empty).
"""

from __future__ import annotations

import csv
import math
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hapjax.errors import HapjaxError

METHODS = ("sobol", "morris")
#: output name -> results.csv column, per study
METRICS = {"explore": {"gamma_per_l": "gamma_per_l_mean", "gamma": "gamma_mean", "l": "l_mean",
                       "covered": "covered_rate"},
           "confusion": {"rate": "rate"}}
DEFAULT_METRICS = {"explore": ("gamma_per_l", "l", "covered"), "confusion": ("rate",)}
METHOD_KEYS = ("method", "parameters", "base_samples", "metrics", "second_order", "levels",
               "resamples", "confidence")
COLUMNS = {"sobol": ("S1", "S1_conf", "ST", "ST_conf"),
           "morris": ("mu", "mu_star", "mu_star_conf", "sigma")}
S2_COLUMNS = ("scenario", "output", "parameter", "parameter_2", "S2", "S2_conf")
INDICES, INDICES_S2, FIGURE = "indices.csv", "indices_s2.csv", "indices.png"


@dataclass(frozen=True)
class GlobalMethod:
    """A validated global method: what SALib samples and how its estimators are called.

    Attributes:
      method: 'sobol' or 'morris'.
      names, bounds: the varied parameters and their (low, high) ranges.
      base_samples: N; Sobol' runs N (2D + 2) settings (N (D + 2) without second order),
        Morris N (D + 1) (N trajectories).
      metrics: output names (keys of METRICS[study]).
      seed: seeds SALib's sampling and its bootstrap (fixed: reruns are identical).
    """

    method: str
    study: str
    names: tuple
    bounds: tuple
    base_samples: int
    metrics: tuple
    second_order: bool = True
    levels: int = 4
    resamples: int = 1000
    confidence: float = 0.95
    seed: int = 0

    def problem(self) -> dict:
        return {"num_vars": len(self.names), "names": list(self.names),
                "bounds": [list(b) for b in self.bounds]}

    @property
    def n_rows(self) -> int:
        d = len(self.names)
        if self.method == "morris":
            return self.base_samples * (d + 1)
        return self.base_samples * (2 * d + 2 if self.second_order else d + 2)

    def config(self) -> dict:
        import SALib

        doc = {"method": self.method, "parameters": {n: list(b) for n, b in zip(self.names, self.bounds)},
               "base_samples": self.base_samples, "rows": self.n_rows, "metrics": list(self.metrics),
               "resamples": self.resamples, "confidence": self.confidence,
               "sample_seed": self.seed,
               "bootstrap_seed": f"numpy.random.default_rng({self.seed}), one per output column",
               "salib": getattr(SALib, "__version__", None) or _salib_version()}
        if self.method == "sobol":
            doc["second_order"] = self.second_order
            doc["sampler"] = "SALib.sample.sobol.sample (scrambled Sobol' sequence, Saltelli scheme)"
        else:
            doc["levels"] = self.levels
            doc["sampler"] = "SALib.sample.morris.sample"
        return doc


def _salib_version() -> str | None:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("SALib")
    except PackageNotFoundError:     # pragma: no cover
        return None


def _number(key, raw, low, high=None, integer=False):
    from hapjax.studies.sweep import check_int

    if integer:
        return check_int(key, raw, low, high)
    try:
        v = float(raw)
        if isinstance(raw, bool) or not math.isfinite(v):
            raise ValueError
    except (TypeError, ValueError):
        raise HapjaxError(f"{key}={raw!r} is not a number") from None
    if not (low < v < high):
        raise HapjaxError(f"{key}={raw!r} is out of range (allowed: a number in ({low:g}, {high:g}))")
    return v


def parse_method(doc: dict, study: str, seed: int) -> GlobalMethod:
    """Validate a sub-study's method keys (`METHOD_KEYS`) into a GlobalMethod."""
    from hapjax.studies.sweep import param_for

    method = doc.get("method")
    if method not in METHODS:
        raise HapjaxError(f"method={method!r} is not a method (allowed: {', '.join(METHODS)})")
    ranges = doc.get("parameters")
    if not isinstance(ranges, dict) or len(ranges) < 2:
        raise HapjaxError("'parameters' must map at least two parameters to [low, high]")
    names, bounds = [], []
    for name, rng in ranges.items():
        p = param_for(name, study)
        if not p.traced or p.kind != "float":
            raise HapjaxError(f"parameters.{name}: only traced real parameters can be varied by "
                              f"{method} (not {p.kind}{'' if p.traced else ', static'})")
        if not isinstance(rng, (list, tuple)) or len(rng) != 2:
            raise HapjaxError(f"parameters.{name}={rng!r} must be [low, high]")
        lo, hi = (p.parse(x) for x in rng)
        if not lo < hi:
            raise HapjaxError(f"parameters.{name}={list(rng)!r}: low must be below high")
        names.append(name)
        bounds.append((lo, hi))
    if "base_samples" not in doc:
        raise HapjaxError("missing key 'base_samples' (N of the sample)")
    n = _number("base_samples", doc["base_samples"], 2, 1 << 20, integer=True)
    if method == "sobol" and n & (n - 1):
        raise HapjaxError(f"base_samples={n} must be a power of 2 for sobol (Sobol' sequences "
                          "keep their balance only then)")
    allowed = METRICS[study]
    metrics = doc.get("metrics", list(DEFAULT_METRICS[study]))
    if isinstance(metrics, str):
        metrics = [metrics]
    if not isinstance(metrics, list) or not metrics:
        raise HapjaxError(f"metrics={metrics!r} must be a list of {', '.join(allowed)}")
    for m in metrics:
        if m not in allowed:
            raise HapjaxError(f"metrics: {m!r} is not an output of the {study} study "
                              f"(allowed: {', '.join(allowed)})")
    second = doc.get("second_order", True)
    if not isinstance(second, bool):
        raise HapjaxError(f"second_order={second!r} must be true or false")
    if method == "morris" and "second_order" in doc:
        raise HapjaxError("second_order applies to sobol only")
    if method == "sobol" and "levels" in doc:
        raise HapjaxError("levels applies to morris only")
    levels = _number("levels", doc.get("levels", 4), 2, 100, integer=True)
    resamples = _number("resamples", doc.get("resamples", 1000), 10, 100000, integer=True)
    conf = _number("confidence", doc.get("confidence", 0.95), 0.0, 1.0)
    return GlobalMethod(method=method, study=study, names=tuple(names), bounds=tuple(bounds),
                        base_samples=n, metrics=tuple(dict.fromkeys(metrics)), second_order=second,
                        levels=levels, resamples=resamples, confidence=conf, seed=seed)


# ============================================================================ SALib calls

def sample(m: GlobalMethod) -> np.ndarray:
    """The (rows, D) sample matrix SALib draws for `m` (deterministic in m.seed)."""
    if m.method == "sobol":
        from SALib.sample import sobol

        X = sobol.sample(m.problem(), m.base_samples, calc_second_order=m.second_order,
                         scramble=True, seed=m.seed)
    else:
        from SALib.sample import morris

        X = morris.sample(m.problem(), m.base_samples, num_levels=m.levels, seed=m.seed)
    return np.asarray(X, np.float64)


def analyze(m: GlobalMethod, X: np.ndarray, Y: np.ndarray) -> dict | None:
    """SALib's indices of one output column Y (rows of X); None when Y is constant."""
    Y = np.asarray(Y, np.float64)
    if Y.shape != (len(X),):
        raise HapjaxError(f"{len(Y)} outputs for a sample of {len(X)} rows")
    if not np.all(np.isfinite(Y)) or np.ptp(Y) == 0:
        return None
    # a Generator, not the int: SALib 1.6's sobol.analyze seeds only `if seed:` (0 would not be)
    rng = np.random.default_rng(m.seed)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        if m.method == "sobol":
            from SALib.analyze import sobol

            return sobol.analyze(m.problem(), Y, calc_second_order=m.second_order,
                                 num_resamples=m.resamples, conf_level=m.confidence, seed=rng)
        from SALib.analyze import morris

        return morris.analyze(m.problem(), X, Y, num_resamples=m.resamples,
                              conf_level=m.confidence, num_levels=m.levels, seed=rng)


def _val(x):
    x = float(x)
    return x if math.isfinite(x) else None


def index_rows(m: GlobalMethod, scenario: str, output: str, res: dict | None):
    """(rows of indices.csv, rows of indices_s2.csv) of one scenario and output."""
    cols = COLUMNS[m.method]
    rows, s2 = [], []
    for i, name in enumerate(m.names):
        rows.append([scenario, output, name] + [None if res is None else _val(res[c][i]) for c in cols])
    if m.method == "sobol" and m.second_order:
        for i in range(len(m.names)):
            for j in range(i + 1, len(m.names)):
                vals = [None, None] if res is None else [_val(res["S2"][i, j]), _val(res["S2_conf"][i, j])]
                s2.append([scenario, output, m.names[i], m.names[j]] + vals)
    return rows, s2


def responses(m: GlobalMethod, results: list[dict], scenarios: list[str]) -> dict:
    """{(scenario, output): (rows,) Y} from results.csv rows laid out scenario-major, then the
    sample's rows in order (the sweep's setting order)."""
    n = m.n_rows
    scen = scenarios or [""]
    if len(results) != n * len(scen):
        raise HapjaxError(f"results hold {len(results)} settings, the sample {n} × {len(scen)} "
                          "scenario(s)")
    out = {}
    for k, sc in enumerate(scen):
        block = results[k * n:(k + 1) * n]
        if sc and any(r["scenario"] != sc for r in block):
            raise HapjaxError(f"results rows {k * n}…{(k + 1) * n - 1} are not all scenario {sc}")
        for metric in m.metrics:
            col = METRICS[m.study][metric]
            out[(sc, metric)] = np.array([np.nan if r[col] in ("", None) else float(r[col])
                                          for r in block], np.float64)
    return out


def write_indices(m: GlobalMethod, X: np.ndarray, Ys: dict, out) -> tuple[list, list]:
    """Analyse every (scenario, output) column and write indices.csv (and indices_s2.csv).

    Returns:
      (indices rows, second-order rows), as written.
    """
    from hapjax.engine.runner import atomic_write_text
    from hapjax.studies.sweep.outputs import _csv_text

    out = Path(out)
    rows, s2 = [], []
    for (sc, metric), Y in Ys.items():
        r, r2 = index_rows(m, sc, metric, analyze(m, X, Y))
        rows += r
        s2 += r2
    atomic_write_text(out / INDICES, _csv_text(("scenario", "output", "parameter") + COLUMNS[m.method], rows))
    if m.method == "sobol" and m.second_order:
        atomic_write_text(out / INDICES_S2, _csv_text(S2_COLUMNS, s2))
    return rows, s2


def design_rows(m: GlobalMethod, X: np.ndarray, fixed: dict) -> tuple[list[str], list[tuple]]:
    """The design of a sample: its columns, then each fixed setting as a constant column."""
    names = list(m.names) + list(fixed)
    consts = tuple(fixed.values())
    return names, [tuple(float(v) for v in x) + consts for x in X]


def finish(m: GlobalMethod, plan, out, plot: bool = True, draw=None) -> tuple[list, list]:
    """After the sweep of a global study: design.csv, indices CSVs and (`plot` and a `draw`er
    from the io layer given) the figure in `out`."""
    from hapjax.studies.sweep.design import DESIGN_FILE, write_design

    out = Path(out)
    names, rows = plan.spec.names, list(plan.spec.rows())
    write_design(out / DESIGN_FILE, names, rows)
    X = np.array([r[:len(m.names)] for r in rows], np.float64)
    with open(out / "results.csv", newline="") as f:
        results = list(csv.DictReader(f))
    Ys = responses(m, results, plan.scenario_names if plan.spec.study == "explore" else [])
    idx, s2 = write_indices(m, X, Ys, out)
    if plot and draw is not None:
        draw.sensitivity(m, idx, out / FIGURE, title=f"{m.method}: N = {m.base_samples}, "
                     f"{len(rows)} settings × {plan.spec.trials} trials")
    return idx, s2
