"""Table II as an inverse problem: CMA-ES (pycma) fits of the model's free numbers to the paper's means.

A study sub-study with `method: cmaes` (see `studies/table2_fit.yaml`) names the free parameters
with a box each (`parameters: {name: [low, high]}`), holds every other name at its `settings`
(the reading among them), and asks pycma's CMA-ES for `population` configurations a
generation, `generations` times. The objective is the paper's Table II in its own standard errors:

    F = Σ_{scenario ∈ I, II, III} Σ_{q ∈ l, Γ/l} ((mean_q − paper mean_q) / (paper σ_q / √10))²

with the paper's Γ/l σ floored at `SD_FLOOR` (it is printed to 0.1, so Scenario II's 0.0 means
below 0.05). Each free number is searched on [0, 1] through a log scale: log(x − low) for a
parameter whose range is (low, ∞) (α and β: log(α − 1), log(β − 1); the Beta parameters and σ:
log x), linear for a bounded one (`stop_coverage`).

Each generation's population is **one sweep over design points** (`make_spec(design=...)`,
scenarios the outer loop), on common random numbers: every member's trial t draws the same
random numbers, so F is a smooth function of the parameters up to the stop rule's integer l.
The sub-study's folder holds:

- `generation_NNN/`: the generation's sweep (results.csv per member and scenario; resumable
  chunk by chunk like any sweep);
- `history.csv`: `generation, member`, the free parameters, `objective`, then the six means
  `{I,II,III}_{l,gamma_per_l}` (and coverage rates), rewritten after each finished generation;
- `best.yaml`: the best configuration evaluated (lowest F, the earliest on ties), as a
  parameter file (`hapjax explore --params best.yaml`);
- `validation/` and `validation.csv`: the best configuration on `validation_trials` fresh trials
  per scenario (seed `validation_seed`), beside the paper's Table II (z in the paper's
  standard errors);
- `region.png`, `convergence.png`; `provenance.json` with the fit's throughput in touches/s.

A killed fit resumes from its last finished generation: pycma is rerun from its seed, each
finished generation's objectives are read back from history.csv instead of being recomputed
(they are what the first run told pycma, to the digit), so the rerun asks for the same
populations and writes the same bytes. pycma draws from its own generator (`randn` option,
`numpy.random.default_rng(seed)`), never from NumPy's global one.
"""

from __future__ import annotations

import csv
import io
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hapjax.errors import HapjaxError

METHOD = "cmaes"
FIT_KEYS = ("study", "description", "method", "parameters", "settings", "trials", "seed", "streams",
            "chunk", "scenarios", "materials", "population", "generations", "sigma0", "restarts",
            "validation_trials", "validation_seed")
#: IPOP-CMA-ES's factor on the population at each restart (pycma's `fmin2` default `incpopsize`)
INCPOPSIZE = 2
#: the paper's Γ/l σ is printed to one decimal: a printed 0.0 is below 0.05
SD_FLOOR = {"l": 0.0, "gamma_per_l": 0.05, "gamma": 0.0}
QUANTITIES = ("l", "gamma_per_l")
PAPER_TRIALS = 10
HISTORY, BEST, VALIDATION = "history.csv", "best.yaml", "validation.csv"
SIG = 6            # significant digits of an evaluated configuration (what best.yaml writes)


# ============================================================================ objective

def paper_targets(scenarios) -> dict:
    """{scenario: {q: (paper mean, paper standard error)}} for q in l, gamma, gamma_per_l."""
    from hapjax.studies.simulate import PAPER_MEANS, PAPER_STDS

    out = {}
    for sc in scenarios:
        if sc not in PAPER_MEANS:
            raise HapjaxError(f"scenario {sc!r}: a Table II fit needs the paper's scenarios "
                              f"(allowed: {', '.join(PAPER_MEANS)})")
        out[sc] = {q: (PAPER_MEANS[sc][q], max(PAPER_STDS[sc][q], SD_FLOOR[q]) / math.sqrt(PAPER_TRIALS))
                   for q in ("l", "gamma", "gamma_per_l")}
    return out


def z_scores(means: dict, targets: dict) -> dict:
    """{(scenario, q): (mean − paper mean) / paper standard error} for the fitted quantities."""
    return {(sc, q): (means[sc][q] - targets[sc][q][0]) / targets[sc][q][1]
            for sc in targets for q in QUANTITIES}


def objective(means: dict, targets: dict) -> float:
    """Sum of squared z-scores of the six Table II means (`means[scenario][q]`)."""
    return float(sum(z * z for z in z_scores(means, targets).values()))


# ============================================================================ the method

def _offset(name: str):
    """The origin of a parameter's log scale (its lower bound), or None for a linear scale."""
    from hapjax.model.settings import PARAMS

    p = PARAMS[name]
    return None if p.low is None or p.high is not None else float(p.low)


def _num(v) -> str:
    """A float as history.csv and results.csv write it (10 significant digits at most)."""
    r = repr(float(v))
    return r if len(r) <= 12 else format(float(v), ".10g")


@dataclass(frozen=True)
class FitMethod:
    """A validated `method: cmaes` sub-study.

    Attributes:
      names, bounds: the free parameters and their (low, high) boxes.
      fixed: ((name, value), ...) every other setting (the reading among them).
      population, generations, sigma0: CMA-ES's λ, its number of generations (over all its runs)
        and its initial step on the [0, 1] scale of every free number.
      restarts: how many times a run that pycma stops before the generations are spent starts
        again from the start with INCPOPSIZE times the population (IPOP-CMA-ES, as pycma's
        `fmin2(restarts=..., incpopsize=2)`); 0: one run.
      seed: seeds pycma and the sweeps' trials; validation_seed the validation's.
    """

    names: tuple
    bounds: tuple
    fixed: tuple
    scenarios: tuple
    trials: int
    population: int
    generations: int
    sigma0: float = 0.25
    restarts: int = 0
    seed: int = 0
    streams: str = "common"
    chunk: int | None = None
    materials: str | None = None
    validation_trials: int = 1000
    validation_seed: int = 1

    runs_itself = True        # study_file: this method runs its own sweeps (no plan of its own)

    # -- the [0, 1] scale
    def _t(self, name, x):
        off = _offset(name)
        return math.log(x - off) if off is not None else x

    def encode(self, values: dict) -> list[float]:
        u = []
        for n, (lo, hi) in zip(self.names, self.bounds):
            a, b = self._t(n, lo), self._t(n, hi)
            u.append(min(1.0, max(0.0, (self._t(n, values[n]) - a) / (b - a))))
        return u

    def decode(self, u) -> dict:
        """Parameter values of a point of [0, 1]^D, rounded to SIG significant digits."""
        out = {}
        for n, (lo, hi), x in zip(self.names, self.bounds, u):
            a, b = self._t(n, lo), self._t(n, hi)
            t = a + float(min(1.0, max(0.0, x))) * (b - a)
            off = _offset(n)
            v = math.exp(t) + off if off is not None else t
            out[n] = min(hi, max(lo, float(f"{v:.{SIG}g}")))
        return out

    def x0(self) -> list[float]:
        """The start: each free parameter's default (the paper's value), or the box's centre
        where the default lies outside the box."""
        from hapjax.model.settings import default_value

        u = []
        for n, (lo, hi) in zip(self.names, self.bounds):
            d = float(default_value(n, "explore"))
            a, b = self._t(n, lo), self._t(n, hi)
            u.append((self._t(n, d) - a) / (b - a) if lo <= d <= hi else 0.5)
        return u

    def options(self) -> dict:
        """pycma's options (its `seed` must not be 0, which pycma reads as "from the clock"; a
        population whose objectives tie — every member stopped at max_touches, say — is
        tolerated for 5 generations before pycma stops)."""
        return {"seed": self.seed + 1, "popsize": self.population, "bounds": [0.0, 1.0],
                "maxiter": self.generations, "verbose": -9, "verb_log": 0, "verb_disp": 0,
                "verb_filenameprefix": "", "tolflatfitness": 5}

    def run_options(self, run: int, done: int) -> dict:
        """pycma's options for run `run` (0: the first) starting after `done` generations."""
        return dict(self.options(), popsize=self.population * INCPOPSIZE ** run, maxiter=self.generations - done)

    def config(self) -> dict:
        import cma

        return {"method": METHOD, "optimizer": f"pycma {cma.__version__} CMAEvolutionStrategy",
                "parameters": {n: list(b) for n, b in zip(self.names, self.bounds)},
                "scales": {n: ("linear" if _offset(n) is None else "log(x)" if _offset(n) == 0
                               else f"log(x - {_offset(n):g})") for n in self.names},
                "fixed": {k: v for k, v in self.fixed}, "scenarios": list(self.scenarios),
                "trials": self.trials, "population": self.population,
                "generations": self.generations, "sigma0": self.sigma0, "seed": self.seed,
                **({"restarts": self.restarts, "incpopsize": INCPOPSIZE} if self.restarts else {}),
                "pycma_options": {k: v for k, v in self.options().items() if not k.startswith("verb")},
                "pycma_randn": "numpy.random.default_rng(seed).standard_normal", "streams": self.streams, "chunk": self.chunk,
                "materials": self.materials or "default",
                "objective": "sum over scenarios I-III of ((mean - paper mean) / (paper sd / sqrt(10)))^2 "
                             "for l and gamma_per_l; paper sd of gamma_per_l floored at 0.05",
                "validation": {"trials": self.validation_trials, "seed": self.validation_seed}}

    def full_values(self, free: dict) -> dict:
        """Every explore name of a configuration: the free values, the fixed ones, defaults."""
        from hapjax.model.settings import PARAMS, default_value, study_params

        fixed = dict(self.fixed)
        if "fill" in fixed:
            fixed["reading"] = fixed.pop("fill")
        out = {}
        for n in study_params("explore"):
            if n == "fill":
                continue
            v = free.get(n, fixed.get(n, default_value(n, "explore")))
            out[n] = float(v) if PARAMS[n].kind == "float" else v
        return out

    def run(self, store, quiet: bool = False, overwrite: bool = False, draw=None) -> dict:
        """Run (or resume) the fit into `store.out` (a study's sub-study folder); `draw` draws its
        figures (`hapjax.io.draw.DRAW`; None: data only)."""
        if store.process_count > 1:
            raise HapjaxError(f"method {METHOD} runs in one process (its generations follow one another)")
        state = store.check(overwrite)
        if state == "overwrite":
            for name in (HISTORY, BEST, VALIDATION):
                (store.out / name).unlink(missing_ok=True)
        store.prepare(overwrite)
        return run_fit(self, store.out, quiet=quiet, config_hash=store.hash, draw=draw)


def parse_method(sub: dict, doc: dict, values: dict | None = None) -> FitMethod:
    """Validate a `method: cmaes` sub-study (`doc`: the study file, for inherited keys;
    `values`: a `--params` file's values for the names the sub-study does not set)."""
    from hapjax.studies import params_file
    from hapjax.studies.sweep import check_int, param_for, parse_values

    for k in sub:
        if k not in FIT_KEYS:
            raise HapjaxError(f"unknown key {k!r} for method {METHOD} (allowed: {', '.join(FIT_KEYS)})")
    if sub.get("study") != "explore":
        raise HapjaxError(f"study={sub.get('study')!r}: method {METHOD} fits the explore study (study: explore)")
    inherit = {k: sub.get(k, doc.get(k)) for k in ("seed", "streams", "trials", "chunk", "materials", "scenarios")}
    if inherit["trials"] is None:
        raise HapjaxError("missing key 'trials' (trials per member and scenario)")
    trials = check_int("trials", inherit["trials"], 2)
    seed = check_int("seed", 0 if inherit["seed"] is None else inherit["seed"], 0, 2**31 - 3)
    streams = "common" if inherit["streams"] is None else inherit["streams"]
    if streams != "common":
        raise HapjaxError(f"streams={streams!r}: a fit compares its members on common random numbers "
                          "(streams: common)")
    scen = inherit["scenarios"] or ["I", "II", "III"]
    if isinstance(scen, str):
        scen = [s.strip() for s in scen.split(",")]
    paper_targets(scen)
    ranges = sub.get("parameters")
    if not isinstance(ranges, dict) or not ranges:
        raise HapjaxError("'parameters' must map the free parameters to [low, high]")
    names, bounds = [], []
    for name, rng in ranges.items():
        p = param_for(name, "explore")
        if not p.traced or p.kind != "float":
            raise HapjaxError(f"parameters.{name}: only traced real parameters can be fitted "
                              f"(not {p.kind}{'' if p.traced else ', static'})")
        if not isinstance(rng, (list, tuple)) or len(rng) != 2:
            raise HapjaxError(f"parameters.{name}={rng!r} must be [low, high]")
        lo, hi = (p.parse(x) for x in rng)
        off = _offset(name)
        if not lo < hi or (off is not None and lo <= off):
            raise HapjaxError(f"parameters.{name}={list(rng)!r}: need {'' if off is None else f'{off:g} < '}"
                              "low < high")
        names.append(name)
        bounds.append((float(lo), float(hi)))
    settings = sub.get("settings") or {}
    if not isinstance(settings, dict):
        raise HapjaxError("'settings' must be a mapping of parameter -> value")
    settings = params_file.settings_with(values or {}, settings, skip=names)
    fixed = []
    for name, raw in settings.items():
        if name in names:
            raise HapjaxError(f"settings.{name}: {name!r} is fitted (in 'parameters')")
        vals = parse_values(name, raw, "explore")
        if len(vals) != 1:
            raise HapjaxError(f"settings.{name}={raw!r}: a fit holds the other parameters fixed: give one value")
        fixed.append((name, vals[0]))

    def need(key, low, high):
        if key not in sub:
            raise HapjaxError(f"missing key {key!r}")
        return check_int(key, sub[key], low, high)

    pop = need("population", 2, 4096)
    gens = need("generations", 1, 10000)
    restarts = check_int("restarts", sub.get("restarts", 0), 0, 8)
    if pop * INCPOPSIZE ** restarts > 65536:
        raise HapjaxError(f"restarts={restarts}: the last run's population {pop * INCPOPSIZE ** restarts} "
                          "exceeds 65536")
    sigma0 = sub.get("sigma0", 0.25)
    if isinstance(sigma0, bool) or not isinstance(sigma0, (int, float)) or not 0 < sigma0 <= 1:
        raise HapjaxError(f"sigma0={sigma0!r} must be a number in (0, 1] (the step on each free number's [0, 1] scale)")
    chunk = None if inherit["chunk"] is None else check_int("chunk", inherit["chunk"], 1)
    vt = check_int("validation_trials", sub.get("validation_trials", 1000), 2)
    vs = check_int("validation_seed", sub.get("validation_seed", seed + 1), 0, 2**31 - 1)
    if vs == seed:
        raise HapjaxError(f"validation_seed={vs}: the validation needs fresh trials (a seed other than {seed})")
    mats = inherit["materials"]
    if mats is not None and not isinstance(mats, str):
        raise HapjaxError(f"materials={mats!r} must be a file path")
    return FitMethod(names=tuple(names), bounds=tuple(bounds), fixed=tuple(fixed), scenarios=tuple(scen),
                     trials=trials, population=pop, generations=gens, sigma0=float(sigma0), restarts=restarts, seed=seed,
                     streams=streams, chunk=chunk, materials=mats, validation_trials=vt,
                     validation_seed=vs)


# ============================================================================ evaluation

def _means_of(results: list[dict], scenarios, n: int) -> list[dict]:
    """Per member: {scenario: {l, gamma, gamma_per_l, covered}} from a sweep's results.csv rows
    (scenario-major, then the design's rows)."""
    out = [{} for _ in range(n)]
    for k, sc in enumerate(scenarios):
        for i in range(n):
            r = results[k * n + i]
            if r["scenario"] != sc:
                raise HapjaxError(f"results.csv row {k * n + i} is scenario {r['scenario']}, not {sc}")
            out[i][sc] = {"l": float(r["l_mean"]), "gamma": float(r["gamma_mean"]),
                          "gamma_per_l": float(r["gamma_per_l_mean"]), "covered": float(r["covered_rate"])}
    return out


class SweepEvaluator:
    """Evaluates a population as one sweep over design points (the engine; the default)."""

    def __init__(self, m: FitMethod, quiet: bool = False):
        self.m, self.quiet = m, quiet

    def _sweep(self, folder: Path, rows: list[dict], trials: int, seed: int, outputs, desc,
               chunk=None) -> list[dict]:
        from hapjax.studies.sweep import execute, make_spec, prepare_sweep

        m = self.m
        names = list(m.names) + [k for k, _ in m.fixed]
        design = (names, [tuple(r[n] for n in m.names) + tuple(v for _, v in m.fixed) for r in rows])
        spec = make_spec("explore", trials, scenarios=list(m.scenarios), materials=m.materials, seed=seed,
                         outputs=outputs, design=design, streams=m.streams)
        plan, store = prepare_sweep(spec, folder, m.chunk if chunk is None else chunk)
        # a sweep that finished (its provenance is written last) is read back, not rewritten
        store.check()
        finished = ((folder / "provenance.json").exists() and (folder / "results.csv").exists()
                    and len(store._done_from(store._manifests())) >= len(plan.chunks))
        if not finished:
            execute(plan, store, quiet=self.quiet, desc=desc)
        with open(folder / "results.csv", newline="") as f:
            return list(csv.DictReader(f))

    def generation(self, folder: Path, g: int, rows: list[dict]) -> list[dict]:
        results = self._sweep(folder, rows, self.m.trials, self.m.seed, ["results"], f"generation {g}")
        return _means_of(results, self.m.scenarios, len(rows))

    def validate(self, folder: Path, row: dict) -> list[dict]:
        from hapjax.studies.sweep import DEFAULT_CHUNKS

        m = self.m
        # the generations' chunk shape (one scenario's population), so that no new compile is needed
        chunk = min(m.chunk or DEFAULT_CHUNKS["explore"], m.population * m.trials)
        return self._sweep(folder, [row], m.validation_trials, m.validation_seed, ["results", "trials"],
                           "validation", chunk)


def throughput(folder: Path) -> dict | None:
    """Touches and compute time of a finished sweep folder (its results.csv and provenance)."""
    import json

    try:
        with open(folder / "results.csv", newline="") as f:
            results = list(csv.DictReader(f))
        wall = float(json.loads((folder / "provenance.json").read_text())["wall_time_s"])
    except (OSError, ValueError, KeyError):
        return None
    return {"touches": sum(round(float(r["l_mean"]) * int(r["trials"])) for r in results),
            "wall_time_s": wall}


# ============================================================================ history

def history_header(m: FitMethod) -> list[str]:
    h = ["generation", "member"] + list(m.names) + ["objective"]
    for sc in m.scenarios:
        h += [f"{sc}_l", f"{sc}_gamma_per_l", f"{sc}_gamma", f"{sc}_covered"]
    return h


def history_rows(m: FitMethod, g: int, members: list[dict], means: list[dict], targets) -> list[list[str]]:
    rows = []
    for i, (vals, mm) in enumerate(zip(members, means)):
        r = [str(g), str(i)] + [repr(vals[n]) for n in m.names]
        cells = []
        for sc in m.scenarios:
            cells += [_num(mm[sc][q]) for q in ("l", "gamma_per_l", "gamma", "covered")]
        back = _row_means(m, dict(zip(history_header(m)[len(r) + 1:], cells)))
        rows.append(r + [_num(objective(back, targets))] + cells)
    return rows


def _row_means(m: FitMethod, row: dict) -> dict:
    return {sc: {q: float(row[f"{sc}_{q}"]) for q in ("l", "gamma_per_l", "gamma", "covered")}
            for sc in m.scenarios}


def read_history(path) -> list[dict]:
    p = Path(path)
    if not p.exists():
        return []
    with open(p, newline="") as f:
        return list(csv.DictReader(f))


def _csv(header, rows) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    w.writerows(rows)
    return buf.getvalue()


# ============================================================================ the fit

def run_fit(m: FitMethod, out, quiet: bool = False, evaluator=None, config_hash: str | None = None,
            draw=None) -> dict:
    """Run (or resume) a CMA-ES fit into folder `out` (`draw`: its figures' drawer, None: none).

    Args:
      evaluator: `generation(folder, g, rows) -> [{scenario: {q: mean}}]` and `validate(folder,
        row) -> results rows` (default `SweepEvaluator`: the engine, one sweep per generation);
        tests inject cheap ones.

    Returns:
      {'best': full values of the best configuration, 'objective': its F, 'generations': run}.
    """
    import cma

    from hapjax.engine import runner

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.time()
    ev = evaluator or SweepEvaluator(m, quiet)
    targets = paper_targets(m.scenarios)
    header = history_header(m)
    done = read_history(out / HISTORY)
    if done and list(done[0]) != header:
        raise HapjaxError(f"{out / HISTORY}: written by another fit (columns differ); rerun with --overwrite")
    hist_rows = [[r[k] for k in header] for r in done]
    rng = np.random.default_rng(m.seed)
    randn = lambda *shape: rng.standard_normal(shape)  # noqa: E731  one stream over every run
    best_per_gen, ran, runs, es = [], 0, [], None

    def end_run(g):             # the run's record: how many generations, why pycma stopped it
        runs[-1].update(generations=g - runs[-1]["start_generation"], stop=sorted(es.stop()))

    for g in range(m.generations):
        if es is None or es.stop():
            if es is not None:
                end_run(g)
                if len(runs) > m.restarts:
                    break
            es = cma.CMAEvolutionStrategy(m.x0(), m.sigma0, dict(m.run_options(len(runs), g), randn=randn))
            runs.append({"start_generation": g, "population": int(es.popsize)})
        X = es.ask()
        members = [m.decode(x) for x in X]
        mine = [r for r in hist_rows if r[0] == str(g)]
        if mine:
            if len(mine) != len(members) or any(
                    r[2:2 + len(m.names)] != [repr(v[n]) for n in m.names] for r, v in zip(mine, members)):
                raise HapjaxError(f"{out / HISTORY}: generation {g} holds other configurations than this "
                                  "fit asks for (another fit's history?); rerun with --overwrite")
        else:
            means = ev.generation(out / f"generation_{g:03d}", g, [m.full_values(v) for v in members])
            mine = history_rows(m, g, members, means, targets)
            hist_rows += mine
            runner.atomic_write_text(out / HISTORY, _csv(header, hist_rows))
            ran += 1
        f = [float(r[len(m.names) + 2]) for r in mine]
        es.tell(X, f)
        best_per_gen.append(min(f))
    n_gen = len(best_per_gen)
    if "generations" not in runs[-1]:
        end_run(n_gen)
    evaluated = [r for r in hist_rows if int(r[0]) < n_gen]
    best_row = best_of([dict(zip(header, r)) for r in evaluated])
    best = m.full_values({n: float(best_row[n]) for n in m.names})
    from hapjax.studies.params_file import dump_params

    note = (f"The best of {len(evaluated)} configurations of a CMA-ES fit of the paper's Table II "
            f"(generation {best_row['generation']}, member {best_row['member']}):\n"
            f"objective {best_row['objective']} (sum of six squared z-scores, {m.trials} trials a member).\n"
            f"hapjax explore --params best.yaml --scenario II --trials {m.validation_trials} --seed "
            f"{m.validation_seed} --out DIR  # the validation's trials")
    runner.atomic_write_text(out / BEST, dump_params(best, note))
    val = ev.validate(out / "validation", best)
    runner.atomic_write_text(out / VALIDATION, validation_csv(val, targets))
    rows_ = [dict(zip(header, r)) for r in evaluated]
    if draw is not None:
        draw.fit_region({_label(m): (rows_, best_row)}, m.scenarios, out / "region.png")
        draw.fit_convergence({_label(m): rows_}, out / "convergence.png")
    if config_hash is not None:
        extra = {"generations": n_gen, "generations_computed_by_this_run": ran,
                 "evaluations": len(evaluated), "best_objective_per_generation": [_num(x) for x in best_per_gen]}
        if m.restarts:
            extra["runs"] = runs
        parts = [throughput(out / f"generation_{g:03d}") for g in range(n_gen)]
        if parts and all(parts):
            touches = sum(p["touches"] for p in parts)
            wall = sum(p["wall_time_s"] for p in parts)
            extra.update(fit_touches=touches, fit_sweep_wall_time_s=round(wall, 3),
                         fit_touches_per_s=round(touches / max(wall, 1e-9), 1),
                         throughput_note="touches of every generation's sweep over the wall time of its "
                                         "sweeps (a resumed sweep counts the time of its last run only)")
        v = throughput(out / "validation")
        if v:
            extra.update(validation_touches=v["touches"],
                         validation_touches_per_s=round(v["touches"] / max(v["wall_time_s"], 1e-9), 1))
        runner.write_provenance(out, runner.provenance(config_hash, m.seed, time.time() - t0, extra))
    return {"best": best, "objective": float(best_row["objective"]), "generations": n_gen,
            "best_per_generation": best_per_gen, "runs": runs}


def _label(m: FitMethod) -> str:
    fx = dict(m.fixed)
    return str(fx.get("reading", fx.get("fill", "nearest")))


VALIDATION_HEADER = ("scenario", "quantity", "mean", "std", "lo", "hi", "trials", "paper_mean", "paper_std",
                     "paper_se", "z", "covered_rate")


def validation_csv(results: list[dict], targets: dict) -> str:
    """The validation beside Table II: per scenario and quantity the mean, std and 95 % interval
    of the fresh trials, the paper's mean, σ and standard error, and z = (mean − paper) / se."""
    from hapjax.studies.simulate import PAPER_STDS

    rows = []
    for r in results:
        sc = r["scenario"]
        for q in ("l", "gamma_per_l", "gamma"):
            mean, se = targets[sc][q]
            z = (float(r[f"{q}_mean"]) - mean) / se
            rows.append([sc, q, r[f"{q}_mean"], r[f"{q}_std"], r[f"{q}_lo"], r[f"{q}_hi"], r["trials"],
                         repr(mean), repr(PAPER_STDS[sc][q]), _num(se), _num(z), r["covered_rate"]])
    return _csv(VALIDATION_HEADER, rows)


# ============================================================================ after a study

def finish_study(out, fits: list[tuple[str, Path]], draw=None) -> None:
    """The study's figures across its fits: `region_SCENARIO.png` (every evaluated configuration
    of each fit, the paper's trials, each fit's best) and `convergence.png`, drawn by `draw`
    (`hapjax.io.draw.DRAW`; None: none)."""
    if draw is None:
        return
    runs, scen = {}, None
    for name, folder in fits:
        hist = read_history(Path(folder) / HISTORY)
        if hist:
            runs[name] = (hist, best_of(hist))
            scen = [h[:-len("_covered")] for h in hist[0] if h.endswith("_covered")]
    if runs:
        draw.fit_region_per_scenario(runs, scen, Path(out))
        draw.fit_convergence({k: v[0] for k, v in runs.items()}, Path(out) / "convergence.png")


def best_of(hist: list[dict]) -> dict:
    """The history row of lowest objective (the earliest on ties)."""
    return min(enumerate(hist), key=lambda x: (float(x[1]["objective"]), x[0]))[1]
