"""Exploration studies from Python: run many trials of a scenario, get NumPy results back.

    >>> import hapjax
    >>> run = hapjax.simulate("II", trials=1000, fill="nearest")
    >>> run.summary()["gamma_per_l"]["mean"]

The driver chunks the trial axis (memory follows `chunk`, not `trials`); trial t always uses
`fold_in(fold_in(key(seed), setting), t)`, so results do not depend on the chunk size.
"""

from __future__ import annotations

import csv
import dataclasses
import io
from dataclasses import dataclass
from importlib import resources

import jax
import numpy as np

from hapjax.engine import cache, xla_cache
from hapjax.engine.cache import broadcast_params, trial_keys  # the kernels', executables kept
from hapjax.engine.devices import (
    batch_mesh,
    device_count,
    padded,
    replicate,
)
from hapjax.engine.kernels import unflatten
from hapjax.errors import HapjaxError
from hapjax.model.config import ExploreConfig
from hapjax.model.materials import MaterialTable, default_table
from hapjax.model.params import ExploreParams
from hapjax.model.scenarios import Scenario, load_scenario


@dataclass
class ExploreRun:
    """Results of `simulate`: per-trial arrays (trials,) and, with trace, per-touch (trials, horizon)."""

    scenario: Scenario
    config: ExploreConfig
    params: ExploreParams
    trial_ids: np.ndarray
    l: np.ndarray
    gamma: np.ndarray
    gamma_per_l: np.ndarray
    covered: np.ndarray
    path: np.ndarray | None = None     # (trials, horizon, 3) voxel coordinates
    e: np.ndarray | None = None
    c: np.ndarray | None = None
    active: np.ndarray | None = None

    @property
    def n(self) -> int:
        return len(self.l)

    def summary(self) -> dict:
        """Mean, std (ddof=1, as Table II) and 95 % interval of the mean of l, Γ, Γ/l; covered rate.

        The intervals follow `hapjax.studies.intervals` (the rule of every hapjax mean): l's stays
        in [0, max_touches], Γ's and Γ/l's above 0, the covered rate's (Wilson) in [0, 1].
        """
        from hapjax.studies.intervals import describe, metric_range, wilson

        out = {}
        horizon = float(np.asarray(self.params.max_touches))
        for k in ("l", "gamma", "gamma_per_l"):
            d = describe(getattr(self, k), *metric_range(k, horizon))
            ci = [d["mean"], d["mean"]] if d["lo"] is None else [d["lo"], d["hi"]]
            out[k] = dict(mean=d["mean"], std=d["std"] or 0.0, ci95=ci)
        k = int(np.sum(self.covered))
        out["covered_rate"] = k / self.n
        out["covered_ci95"] = list(wilson(k, self.n))
        out["trials"] = self.n
        return out

    def to_frame(self):
        """The trials as a pandas DataFrame: one row per trial, `scenario, trial, l, gamma,
        gamma_per_l, covered` (the columns of trials.csv, at full precision)."""
        import pandas as pd

        return pd.DataFrame({"scenario": [self.scenario.name] * self.n, "trial": self.trial_ids.astype(np.int64),
                             "l": self.l.astype(np.int64), "gamma": self.gamma, "gamma_per_l": self.gamma_per_l,
                             "covered": self.covered.astype(bool)})

    def trials_csv(self) -> str:
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(["scenario", "trial", "l", "gamma", "gamma_per_l", "covered"])
        for i in range(self.n):
            w.writerow([self.scenario.name, int(self.trial_ids[i]), int(self.l[i]),
                        f"{float(self.gamma[i]):.6g}", f"{float(self.gamma_per_l[i]):.6g}",
                        int(bool(self.covered[i]))])
        return buf.getvalue()

    def trace_csv(self) -> str:
        """`trial,touch,x,y,z,e,c`: every touch's voxel and the texture/compliance it sensed."""
        if self.path is None:
            raise HapjaxError("this run kept no trace (simulate(..., trace=True))")
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(["trial", "touch", "x", "y", "z", "e", "c"])
        for i in range(self.n):
            for j in range(int(self.l[i])):
                x, y, z = (int(q) for q in self.path[i, j])
                w.writerow([int(self.trial_ids[i]), j, x, y, z, repr(float(self.e[i, j])), repr(float(self.c[i, j]))])
        return buf.getvalue()

    def visit_counts(self) -> np.ndarray:
        """(X, Y, Z) number of touches per voxel over all trials (needs trace)."""
        if self.path is None:
            raise HapjaxError("visit counts need a trace (simulate(..., trace=True))")
        counts = np.zeros(self.scenario.shape, np.int64)
        m = self.active.astype(bool)
        p = self.path[m]
        np.add.at(counts, (p[:, 0], p[:, 1], p[:, 2]), 1)
        return counts


def simulate(scenario: str | Scenario, trials: int = 10, *, table: MaterialTable | None = None,
             params: ExploreParams | str | None = None, reading: str | None = None, policy: str | None = None,
             fill: str | None = None, tie: str | None = None,
             noise: float | None = None, max_touches: int | None = None, seed: int = 0,
             setting: int = 0, chunk: int | None = None, trace: bool = False, kernel: str = "fast",
             progress: bool = False, first_trial: int = 0, n_devices: int | None = None) -> ExploreRun:
    """Run `trials` exploration trials of one scenario and one parameter setting.

    Args:
      scenario: 'I', 'II', 'III', a file path, or a Scenario.
      trials: number of trials (ids first_trial .. first_trial + trials − 1).
      table: material table (default: the shipped fitted table).
      params: traced parameters (default ExploreParams()), or a parameter file
        (`hapjax.studies.params_file`: its traced values, reading and policy; the other
        arguments, when given, win); `noise`/`max_touches` override fields.
      reading: how π_tar sees unvisited voxels: a name of `hapjax.model.readings.readings()`
        (default 'nearest') or 'FILE.py:NAME'; `fill` is its older name ('nearest'|'prior').
      policy: the next-touch rule (`hapjax.model.policies`; default 'pi_tar', the paper's).
      tie: argmax ties, 'first' (lowest index) or 'random'.
      seed, setting: key of trial t is fold_in(fold_in(key(seed), setting), t); setting 0 (the
        default) is the common stream every sweep setting draws (`hapjax.engine.streams`), so a
        run here gives the trials of any sweep setting with the same parameters and seed.
      chunk: trials per compiled batch (default `default_chunk(config)`: 2048 on the window
        kernel, 4096 on the generic kernel; both run them through slots that refill as trials
        stop, so that memory follows the slots, not the chunk).
      trace: keep per-touch voxels and samples.
      kernel: 'fast' (windowed, proved argmax; default), 'incremental' or 'dense'
        (the reference); all give the same trials touch for touch.
      progress: tqdm bar on stderr.
      n_devices: local devices each chunk is sharded over (default: all; the `hapjax` command
        makes one XLA CPU device per core). A chunk is padded to a multiple of it; the trials do
        not depend on it.

    Returns:
      ExploreRun with NumPy arrays.
    """
    xla_cache.enable_for_api()        # a second process loads the kernels instead of compiling them
    if trials < 1:
        raise HapjaxError(f"trials={trials!r} must be ≥ 1")
    if chunk is not None and chunk < 1:
        raise HapjaxError(f"chunk={chunk!r} must be ≥ 1")
    n_dev = device_count(n_devices)
    table = table or default_table()
    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario, table)
    # the name is static pytree data: the kernel never reads it, so blank it for the kernel and
    # let every scenario of one shape share one compile
    sc_kernel = dataclasses.replace(sc, name="")
    if params is not None and not isinstance(params, ExploreParams):
        from hapjax.studies import params_file

        values = params_file.as_values(params)
        _, static = params_file.split(values)
        params = params_file.explore_params(values)
        if fill is None:
            reading = static.get("reading") if reading is None else reading
        policy = static.get("policy") if policy is None else policy
        tie = static.get("tie") if tie is None else tie
    params = params or ExploreParams()
    if noise is not None:
        params = params.replace(noise=float(noise))
    if max_touches is not None:
        params = params.replace(max_touches=int(max_touches))
    horizon = int(params.max_touches)
    config = ExploreConfig(reading, tie=tie or "first", horizon=horizon, policy=policy or "pi_tar", fill=fill)
    chunk = default_chunk(config, kernel) if chunk is None else chunk
    ids = np.arange(first_trial, first_trial + trials)
    parts = []
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=trials, unit="trial", desc=f"explore {sc.name}", leave=False)
    # every call has one shape (the last chunk padded), a multiple of the device count
    size = padded(min(chunk, trials), n_dev)
    mesh = batch_mesh(n_dev)
    tab, scn = replicate((table, sc_kernel), mesh)
    for lo in range(0, trials, chunk):
        cid = ids[lo:lo + chunk]
        n = len(cid)
        pad = np.concatenate([cid, np.full(size - n, cid[-1])]) if n < size else cid
        p, keys = broadcast_params(params, len(pad), mesh), trial_keys(seed, pad, setting, mesh)
        res = cache.run_batch(tab, scn, p, keys, config, trace, kernel, mesh)   # loads a kept executable
        res = jax.tree_util.tree_map(lambda x, n=n: np.asarray(x)[:n], res)
        check_finite_maps(res, config, cid)
        parts.append(res)
        if bar:
            bar.update(n)
    if bar:
        bar.close()
    cat = {k: np.concatenate([getattr(p, k) for p in parts]) for k in ("l", "gamma", "gamma_per_l", "covered")}
    run = ExploreRun(scenario=sc, config=config, params=params, trial_ids=ids, **cat)
    if trace:
        path = np.concatenate([p.path for p in parts])
        run.path = np.asarray(unflatten(path, sc.shape))
        run.e = np.concatenate([p.e for p in parts])
        run.c = np.concatenate([p.c for p in parts])
        run.active = np.concatenate([p.active for p in parts])
    return run


#: Trials per compiled batch by default: both kernels run them through slots per device
#: (`window.SLOTS`, `pool.SLOTS`) that take the next trial when theirs stops, and a longer queue
#: per call leaves fewer slots idle at its end (docs/performance.md).
CHUNK = {"fast": 2048, "generic": 4096}


def default_chunk(config: ExploreConfig, kernel: str = "fast") -> int:
    """Trials per compiled batch when none is given: `CHUNK` of the kernel the run lands on."""
    return CHUNK["generic" if kernel == "generic" or not config.windowed else "fast"]


def check_finite_maps(res, config: ExploreConfig, trial_ids) -> None:
    """Raise if the generic kernel flagged a trial: a non-finite map of the reading, or a policy's
    index outside the grid, at some touch."""
    if res.bad is None:
        return
    bad = np.flatnonzero(res.bad)
    if bad.size:
        raise HapjaxError(f"reading {config.reading!r} with policy {config.policy!r} gave a non-finite map "
                          f"(NaN or inf) or an index outside the grid in {bad.size} trial(s), the first "
                          f"trial {int(trial_ids[bad[0]])}")


def paper_table2() -> dict[str, dict[str, np.ndarray]]:
    """The paper's Table II: {scenario: {'l', 'gamma', 'gamma_per_l'}} (10 trials each)."""
    text = resources.files("hapjax.data").joinpath("paper/exploration_table.csv").read_text()
    rows = list(csv.DictReader(io.StringIO(text)))
    out = {}
    for sc in ("I", "II", "III"):
        r = [x for x in rows if x["scenario"] == sc]
        out[sc] = {k: np.array([float(x[k]) for x in r]) for k in ("l", "gamma", "gamma_per_l")}
    return out


#: The paper's Table II μ and σ rows as printed (the printed μ of Γ/l is not the mean of its
#: printed rows: Scenario I trial 8 prints 0.4 for 0.04, see SPEC "Known slips").
PAPER_MEANS = {"I": dict(l=31.2, gamma=4.2, gamma_per_l=0.2),
               "II": dict(l=50.2, gamma=28.6, gamma_per_l=0.6),
               "III": dict(l=47.2, gamma=10.3, gamma_per_l=0.2)}
PAPER_STDS = {"I": dict(l=4.5, gamma=5.3, gamma_per_l=0.1),
              "II": dict(l=5.0, gamma=7.2, gamma_per_l=0.0),
              "III": dict(l=3.7, gamma=5.9, gamma_per_l=0.1)}


def table2_rows(run: ExploreRun, n_rows: int = 10) -> list[dict]:
    """Table II layout for one scenario: trials 1..n_rows, then μ and σ of those rows and of all
    trials, each beside the paper's numbers (when the scenario is one of the paper's)."""
    paper = paper_table2().get(run.scenario.name)
    rows = []
    k = min(n_rows, run.n)
    for i in range(k):
        r = dict(row=str(i + 1), l=int(run.l[i]), gamma=round(float(run.gamma[i]), 2),
                 gamma_per_l=round(float(run.gamma_per_l[i]), 3))
        if paper is not None and i < len(paper["l"]):
            r.update(paper_l=paper["l"][i], paper_gamma=paper["gamma"][i], paper_gamma_per_l=paper["gamma_per_l"][i])
        rows.append(r)

    def stat(fn, sel, label, printed):
        r = dict(row=label)
        for q in ("l", "gamma", "gamma_per_l"):
            r[q] = round(float(fn(getattr(run, q)[sel].astype(np.float64))), 3)
        if paper is not None:
            for q in ("l", "gamma", "gamma_per_l"):
                r["paper_" + q] = printed[run.scenario.name][q]
        return r

    sd = lambda x: np.std(x, ddof=1) if len(x) > 1 else 0.0  # noqa: E731
    rows.append(stat(np.mean, slice(0, k), f"mu ({k} trials)", PAPER_MEANS))
    rows.append(stat(sd, slice(0, k), f"sigma ({k} trials)", PAPER_STDS))
    if run.n > k:
        rows.append(stat(np.mean, slice(None), f"mu ({run.n} trials)", PAPER_MEANS))
        rows.append(stat(sd, slice(None), f"sigma ({run.n} trials)", PAPER_STDS))
    return rows
