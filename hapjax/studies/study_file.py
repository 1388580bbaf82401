"""YAML studies: several sweeps in one file, each written to its own subfolder, each resumable.

A study file (see `studies/noise.yaml`)::

    out: results/studies/noise  # default output folder (relative to the working directory)
    seed: 0                     # defaults for every sub-study: seed, streams, trials, chunk,
    trials: 20                  # materials, scenarios (explore only)
    studies:
      recognition:              # subfolder name
        study: confusion
        trials: 400
        settings:               # name: list, "start:stop:num" (quote it), or one value
          noise: [0, 0.25, 0.5, 1.0]
          samples: [1, 5]
      exploration:
        study: explore
        scenarios: [I, II, III]
        settings: {noise: "0:1:5", fill: [nearest, prior]}
        outputs: [results, trials, plot]

A scenario in `scenarios:` is a built-in name, a YAML shape file, or an entry with what goes
with it: `{scenario: my_map.npy, start: [3, 5, 0], task: [M8, M10], name: mine}` (an `.npy` map
of material numbers 1..N needs start and task; `name` is optional). Paths are relative to the
working directory. Each sub-study's config records the maps' hashes and given starts and tasks.

A sub-study may give `design: FILE.csv` (explicit settings, `hapjax.studies.sweep.design`)
instead of `settings`, or be a global sensitivity study (`method: sobol` or `morris`, with
`parameters`, `base_samples`, `metrics`, … — `hapjax.studies.sensitivity`, `studies/global.yaml`):
SALib draws the design, the sweep runs it, and the indices are written beside its results; or
a fit of Table II (`method: cmaes`, `hapjax.studies.fit`, `studies/table2_fit.yaml`), which runs
one sweep per generation into its folder.

Every sub-study is validated (keys, parameter names, types, ranges, files) and every output
folder checked before anything is written. The study folder holds `config.yaml` (all sub-study
configs), `provenance.json` and one run folder per sub-study (`hapjax.engine.runner` layout).
"""

from __future__ import annotations

import re
import time
from dataclasses import dataclass
from pathlib import Path

from hapjax.errors import HapjaxError
from hapjax.studies.params_file import read_yaml_file

STUDY_FORMAT = "hapjax-study/1"
TOP_KEYS = ("name", "description", "out", "seed", "streams", "trials", "chunk", "materials", "scenarios",
            "studies")
SUB_KEYS = ("study", "description", "scenarios", "materials", "settings", "design", "figure", "trials", "seed",
            "streams", "chunk", "outputs", "method", "parameters", "base_samples", "metrics", "second_order",
            "levels", "resamples", "confidence")
INHERITED = ("seed", "streams", "trials", "chunk", "materials", "scenarios")
METHOD_ONLY = ("parameters", "base_samples", "metrics", "second_order", "levels", "resamples",
               "confidence")
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")


def read_yaml(path) -> dict:
    """Parse a study file; unreadable files and YAML errors become one-line HapjaxErrors."""
    p = Path(path)
    doc = read_yaml_file(p, f"study file {str(p)!r}")
    if not isinstance(doc, dict):
        raise HapjaxError(f"study file {str(p)!r}: must be a mapping with keys {', '.join(TOP_KEYS)}")
    return doc


@dataclass
class SubStudy:
    name: str
    spec: object          # SweepSpec
    chunk: int | None
    method: object = None  # GlobalMethod (hapjax.studies.sensitivity) or None
    figure: str | None = None  # an extra figure of the results (FIGURES)


#: Extra figures a sub-study may ask for (`figure:`), drawn from its results.csv.
FIGURES = ("paper_table2",)


@dataclass
class Study:
    source: str
    name: str
    out: str | None
    subs: list


def _check_keys(doc: dict, allowed, where: str) -> None:
    for k in doc:
        if k not in allowed:
            raise HapjaxError(f"{where}: unknown key {k!r} (allowed: {', '.join(allowed)})")


def parse_study(doc: dict, source: str = "study", params=None) -> Study:
    """Validate a parsed study document into sweep specs (no files read, nothing written).

    `params`: a parameter file (`hapjax.studies.params_file`) whose values every explore
    sub-study takes for the names it neither sets nor varies."""
    from hapjax.studies import params_file
    from hapjax.studies.sweep import check_int, make_spec

    values = params_file.as_values(params)

    _check_keys(doc, TOP_KEYS, source)
    subs_doc = doc.get("studies")
    if not isinstance(subs_doc, dict) or not subs_doc:
        raise HapjaxError(f"{source}: 'studies' must be a non-empty mapping of name -> sub-study")
    subs = []
    for name, sub in subs_doc.items():
        where = f"{source}: studies.{name}"
        if not isinstance(name, str) or not _NAME.match(name):
            raise HapjaxError(f"{source}: sub-study name {name!r} must be letters, digits, '_', '.', "
                              "'-' (it names a folder)")
        if not isinstance(sub, dict):
            raise HapjaxError(f"{where}: must be a mapping with keys {', '.join(SUB_KEYS)}")
        if sub.get("method") == "cmaes":      # a fit runs its own sweeps (hapjax.studies.fit)
            from hapjax.studies.fit import parse_method

            try:
                subs.append(SubStudy(name=name, spec=None, chunk=None, method=parse_method(sub, doc, values)))
            except HapjaxError as e:
                raise HapjaxError(f"{where}: {e}") from None
            continue
        _check_keys(sub, SUB_KEYS, where)
        if "study" not in sub:
            raise HapjaxError(f"{where}: missing key 'study' (allowed: explore, confusion)")
        kw = {k: sub.get(k, doc.get(k)) for k in INHERITED}
        if sub["study"] == "confusion" and "scenarios" not in sub:
            kw["scenarios"] = None
        if kw["trials"] is None:
            raise HapjaxError(f"{where}: missing key 'trials' (here or at the top of the file)")
        settings = sub.get("settings") or {}
        if not isinstance(settings, dict):
            raise HapjaxError(f"{where}: 'settings' must be a mapping of parameter -> values")
        outputs = sub.get("outputs")
        if outputs is not None and not isinstance(outputs, list):
            raise HapjaxError(f"{where}: outputs={outputs!r} must be a list (results, trials, plot)")
        method = None
        try:
            seed = check_int("seed", 0 if kw["seed"] is None else kw["seed"], 0)
            sets, design = list(settings.items()), sub.get("design")
            if design is not None and not isinstance(design, str):
                raise HapjaxError(f"design={design!r} must be a CSV file path")
            if "method" in sub:
                if sub["study"] == "explore":
                    settings = params_file.settings_with(values, settings, skip=sub.get("parameters") or ())
                method, sets, design = _global(sub, settings, seed)
            else:
                extra = [k for k in sub if k in METHOD_ONLY]
                if extra:
                    raise HapjaxError(f"{extra[0]!r} needs 'method' (sobol, morris or cmaes)")
                if sub["study"] == "explore":
                    sets, design = params_file.sweep_inputs(values, sets, design, "explore")
            spec = make_spec(sub["study"], kw["trials"], sets, scenarios=kw["scenarios"],
                             materials=kw["materials"], seed=seed, outputs=outputs, design=design,
                             streams="common" if kw["streams"] is None else kw["streams"])
            chunk = None if kw["chunk"] is None else check_int("chunk", kw["chunk"], 1)
            figure = sub.get("figure")
            if figure is not None and (figure not in FIGURES or sub["study"] != "explore"):
                raise HapjaxError(f"figure={figure!r} is not allowed (allowed for explore: {', '.join(FIGURES)})")
        except HapjaxError as e:
            raise HapjaxError(f"{where}: {e}") from None
        subs.append(SubStudy(name=name, spec=spec, chunk=chunk, method=method, figure=figure))
    out = doc.get("out")
    if out is not None and not isinstance(out, str):
        raise HapjaxError(f"{source}: out={out!r} must be a folder path")
    return Study(source=source, name=str(doc.get("name", Path(source).stem)), out=out, subs=subs)


def _global(sub: dict, settings: dict, seed: int):
    """A `method:` sub-study: its GlobalMethod and its sample as a design (SALib draws it)."""
    from hapjax.studies import sensitivity
    from hapjax.studies.sweep import check_study, parse_values

    study = check_study(sub["study"])
    if "design" in sub:
        raise HapjaxError("'design' and 'method' exclude each other (the method draws the design)")
    m = sensitivity.parse_method(sub, study, seed)
    fixed = {}
    for name, raw in settings.items():
        if name in m.names:
            raise HapjaxError(f"settings.{name}: {name!r} is varied by the method (in 'parameters')")
        vals = parse_values(name, raw, study)
        if len(vals) != 1:
            raise HapjaxError(f"settings.{name}={raw!r}: a {m.method} study holds the other "
                              "parameters fixed: give one value")
        fixed[name] = vals[0]
    names, rows = sensitivity.design_rows(m, sensitivity.sample(m), fixed)
    return m, [], (names, rows)


def load_study(path, params=None) -> Study:
    return parse_study(read_yaml(path), str(path), params)


def prepare_study(study: Study, out=None, overwrite: bool = False, *, coordinator=None,
                  num_processes=None, process_id=None):
    """Plan every sub-study and check every folder, writing nothing.

    `coordinator`, `num_processes`, `process_id` (all three or none) join this process to a run
    over several JAX processes first (see `hapjax.studies.sweep.run_sweep`).

    Returns:
      (top store, [(sub-study, plan, store), ...]).
    """
    from hapjax.engine.processes import check_args, join
    from hapjax.engine.runner import ChunkStore
    from hapjax.studies.sweep import plan_sweep

    check_args(coordinator, num_processes, process_id)
    out = out if out is not None else study.out
    if out is None:
        raise HapjaxError(f"{study.source}: no output folder: give --out or 'out:' in the file")
    out = Path(out)
    pi, pc = join(coordinator, num_processes, process_id)
    plans = []
    for sub in study.subs:
        if getattr(sub.method, "runs_itself", False):     # a fit: its own sweeps, planned as it runs
            plans.append((sub, None))
            continue
        try:
            plan = plan_sweep(sub.spec, sub.chunk)
        except HapjaxError as e:
            raise HapjaxError(f"{study.source}: studies.{sub.name}: {e}") from None
        if sub.method is not None:
            plan.config["method"] = sub.method.config()
        plans.append((sub, plan))
    import hapjax

    config = {"format": STUDY_FORMAT, "hapjax": hapjax.__version__, "name": study.name,
              "studies": {sub.name: plan.config if plan else sub.method.config() for sub, plan in plans}}
    top = ChunkStore(out, config, n_chunks=0, process_index=pi, process_count=pc)
    top.check(overwrite)
    runs = []
    for sub, plan in plans:
        store = (ChunkStore(out / sub.name, sub.method.config(), n_chunks=0, process_index=pi, process_count=pc)
                 if plan is None else
                 ChunkStore(out / sub.name, plan.config, n_chunks=len(plan.chunks),
                            chunk_size=plan.chunk, process_index=pi, process_count=pc))
        store.check(overwrite)
        runs.append((sub, plan, store))
    return top, runs


def run_study(path, out=None, quiet: bool = False, overwrite: bool = False, *,
              coordinator=None, num_processes=None, process_id=None, draw=None, params=None) -> Path:
    """Validate, run (or resume) every sub-study of a study file; returns the study folder.

    `draw`: the io layer's drawer for the figures (`hapjax.io.draw.DRAW`; None: data only).

    `coordinator`, `num_processes`, `process_id`: split every sub-study's chunks over several
    JAX processes (all three or none; see `hapjax.studies.sweep.run_sweep`)."""
    from hapjax.engine import runner
    from hapjax.studies.sweep import execute

    t0 = time.time()
    study = load_study(path, params)
    top, runs = prepare_study(study, out, overwrite, coordinator=coordinator,
                              num_processes=num_processes, process_id=process_id)
    top.prepare(overwrite)
    walls = {}
    for sub, plan, store in runs:
        t1 = time.time()
        if plan is None:
            sub.method.run(store, quiet=quiet, overwrite=overwrite, draw=draw)
            walls[sub.name] = round(time.time() - t1, 3)
            continue
        execute(plan, store, overwrite=overwrite, quiet=quiet, desc=sub.name, draw=draw)
        if sub.method is not None and store.process_index == 0:
            from hapjax.studies.sensitivity import finish

            finish(sub.method, plan, store.out, plot="plot" in plan.spec.outputs, draw=draw)
        if sub.figure == "paper_table2" and store.process_index == 0 and draw is not None:
            draw.readings_vs_paper(store.out / "results.csv", store.out / "l_vs_gamma_per_l.png")
        walls[sub.name] = round(time.time() - t1, 3)
    fits = [(sub.name, store.out) for sub, plan, store in runs if plan is None]
    if fits and top.process_index == 0:
        from hapjax.studies.fit import finish_study

        finish_study(top.out, fits, draw=draw)
    if top.process_index == 0:
        runner.write_provenance(top.out, runner.provenance(
            top.hash, None, time.time() - t0,
            {"study_file": str(path), "sub_wall_time_s": walls, "processes": top.process_count,
             "sub_seeds": {sub.name: plan.spec.seed if plan else sub.method.seed for sub, plan, _ in runs}}))
    runner.barrier(f"hapjax-study-{top.hash[:12]}", top.process_count)
    return top.out
