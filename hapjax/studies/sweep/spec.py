"""What a sweep is: the swept names and their values, parsed and checked (`SweepSpec`, `make_spec`)."""

from __future__ import annotations

import itertools
import os
from dataclasses import dataclass, fields
from typing import Iterable

import numpy as np

from hapjax.engine.streams import STREAMS
from hapjax.errors import HapjaxError
from hapjax.model.params import ExploreParams
from hapjax.model.settings import (  # noqa: F401  (re-exported: the sweep package's API)
    PARAMS,
    PLUGINS,
    STUDIES,
    STUDY_DEFAULTS,
    Param,
    check_study,
    default_value,
    param_for,
    study_params,
)
from hapjax.studies.sweep.design import parse_design, product_axes

OUTPUTS = ("results", "trials", "plot")
#: Items per chunk by study: an exploration trial holds O(voxels × materials) state, a
#: confusion trial a few numbers (hapjax.studies.confusion measured 2^15…2^17 as the sweet spot).
DEFAULT_CHUNKS = {"explore": 512, "confusion": 1 << 16}
DEFAULT_CHUNK = None    # None: the study's default
MAX_SEED = 2**31 - 1
SWEEP_FORMAT = "hapjax-sweep/1"
EXPLORE_FIELDS = tuple(f.name for f in fields(ExploreParams))
EXPLORE_COLUMNS = ("scenario", "trial", "l", "gamma", "gamma_per_l", "covered")
Z95 = 1.959963984540054

SETTING_ORDER = ("scenario (explore only), then the swept names in the order given; "
                 "the last name varies fastest (itertools.product)")
DESIGN_ORDER = "scenario (explore only), then the design's rows in the order given"


# ============================================================================ parsing

def _tidy(v: float) -> float:
    """Round a computed float to 12 significant digits (0.30000000000000004 -> 0.3)."""
    return float(f"{v:.12g}")


def parse_values(name: str, raw, study: str) -> tuple:
    """Values of one swept name: a list `a,b,c`, a range `start:stop:num` or a YAML list/scalar.

    `start:stop:num` is an inclusive linspace of `num` values (rounded to integers for integer
    parameters). Every value is type- and range-checked by `Param.parse`.

    Raises:
      HapjaxError naming the key, the value and what is allowed.
    """
    p = param_for(name, study)
    if isinstance(raw, (list, tuple)):
        items = list(raw)
        if any(isinstance(x, (list, tuple, dict)) for x in items):
            raise HapjaxError(f"{name}={raw!r}: values must be scalars (allowed: {p.allowed()})")
    elif isinstance(raw, str) and ":" in raw and p.kind in PLUGINS:
        items = [x for x in raw.split(",")]          # FILE.py:NAME holds a colon, not a range
    elif isinstance(raw, str) and ":" in raw:
        if p.kind == "choice":
            raise HapjaxError(f"{name}={raw!r}: a range start:stop:num needs a numeric parameter "
                              f"(allowed: {p.allowed()})")
        parts = raw.split(":")
        if len(parts) != 3:
            raise HapjaxError(f"{name}={raw!r}: a range is start:stop:num (e.g. 0:1:5)")
        start, stop = (p.parse(x) for x in parts[:2])
        try:
            num = int(parts[2])
        except ValueError:
            num = 0
        if num < 1 or str(num) != parts[2].strip():
            raise HapjaxError(f"{name}={raw!r}: num={parts[2]!r} in start:stop:num must be an "
                              "integer ≥ 1")
        if float(stop) < float(start):
            raise HapjaxError(f"{name}={raw!r}: a range start:stop:num goes up from start to stop, and "
                              f"{stop!r} < {start!r}; swap them, or list the values")
        grid = np.linspace(float(start), float(stop), num)
        items = [int(round(v)) for v in grid] if p.kind == "int" else [_tidy(v) for v in grid]
    elif isinstance(raw, str):
        items = [x.strip() for x in raw.split(",")]
    else:
        items = [raw]
    if not items or any(isinstance(x, str) and not x for x in items):
        raise HapjaxError(f"{name}={raw!r}: empty value (allowed: {p.allowed()})")
    vals = []
    for x in items:
        if isinstance(x, bool):
            raise HapjaxError(f"{name}={x!r} is not {'a choice' if p.kind == 'choice' else 'a number'} "
                              f"(allowed: {p.allowed()})")
        v = p.parse(x)
        if v in vals:
            raise HapjaxError(f"{name}={raw!r}: value {v!r} is given twice")
        vals.append(v)
    return tuple(vals)


def parse_set(text: str) -> tuple[str, str]:
    """`NAME=VALUES` of a --set option."""
    name, sep, raw = str(text).partition("=")
    if not sep or not name.strip():
        raise HapjaxError(f"--set {text!r} must be NAME=v1,v2,… or NAME=start:stop:num")
    return name.strip(), raw.strip()


def check_int(key: str, raw, low: int, high: int | None = None) -> int:
    """An integer option (trials, seed, chunk) checked against [low, high]."""
    if isinstance(raw, bool):
        raw = "bool"
    try:
        f = float(raw)
        if not f.is_integer():
            raise ValueError
        v = int(f)
    except (TypeError, ValueError, OverflowError):
        raise HapjaxError(f"{key}={raw!r} is not an integer (allowed: an integer ≥ {low}"
                          f"{'' if high is None else f' and ≤ {high}'})") from None
    if v < low or (high is not None and v > high):
        raise HapjaxError(f"{key}={raw!r} is out of range (allowed: an integer ≥ {low}"
                          f"{'' if high is None else f' and ≤ {high}'})")
    return v


# ============================================================================ spec

@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep (no files read yet).

    Attributes:
      study: 'explore' or 'confusion'.
      trials: trials per setting (confusion: per true material).
      axes: ((name, values), ...) in product order.
      scenarios: explore only: each a built-in name or file path (str), or a `ScenarioEntry`
        (a file or `Scenario` object with its start, task or name given beside it).
      materials: material table file or None for the shipped table.
      seed: base seed of every key.
      outputs: which of 'results', 'trials', 'plot' to write (results always).
      horizon: scan length; None for the largest max_touches of the sweep.
      design: None for the product of `axes`, else (names, rows): an explicit list of settings
        (rows of parsed values, one per name) that is not a Cartesian product (`make_spec`
        stores a design that is one as its product, so both describe their runs alike).
      streams: 'common' (every setting's trial t draws the same random numbers) or
        'independent' (each setting its own), `hapjax.engine.rng.STREAMS`.
    """

    study: str
    trials: int
    axes: tuple = ()
    scenarios: tuple = ("I",)
    materials: str | None = None
    seed: int = 0
    outputs: tuple = OUTPUTS
    horizon: int | None = None
    design: tuple | None = None
    streams: str = "common"

    @property
    def names(self) -> list[str]:
        """The names each setting gives a value (the rest keep their defaults)."""
        return list(self.design[0]) if self.design is not None else [n for n, _ in self.axes]

    def rows(self) -> Iterable[tuple]:
        """The settings (one tuple of values per setting, in `names` order), before scenarios."""
        if self.design is not None:
            return iter(self.design[1])
        return itertools.product(*(vals for _, vals in self.axes))


def make_spec(study, trials, sets: Iterable[tuple[str, object]] = (), scenarios=None,
              materials=None, seed=0, outputs=None, horizon=None, design=None,
              streams="common") -> SweepSpec:
    """Validate every field of a sweep and build its spec.

    Args:
      sets: (name, raw values) pairs, e.g. from `--set NAME=...`, or a mapping name -> values.
      scenarios: the scenarios (explore; default ['I']; must be None for confusion): each a
        built-in name or a file path (YAML shape file, `.npy` map of 1-based material numbers), a
        mapping {scenario, start, task, name} (a study file's entry; a `.npy` map needs start
        and task), a `Scenario` object, or a `ScenarioEntry` (`hapjax.model.scenarios`).
      design: instead of `sets`, an explicit list of settings: a CSV file (a header of names,
        one row per setting), a mapping name -> column of values, or (names, rows)
        (`hapjax.studies.sweep.design.parse_design`).
      streams: 'common' (default: trial t of every setting draws the same random numbers) or
        'independent' (each setting folds in its own index).
    """
    study = check_study(study)
    trials = check_int("trials", trials, 1)
    seed = check_int("seed", seed, 0, MAX_SEED)
    if streams not in STREAMS:
        raise HapjaxError(f"streams={streams!r} is not allowed (allowed: {', '.join(STREAMS)})")
    axes, seen = [], set()
    if isinstance(sets, dict):
        sets = list(sets.items())
    elif isinstance(sets, (str, bytes)) or not hasattr(sets, "__iter__"):
        raise HapjaxError(f"sets={sets!r} must be a mapping name -> values or (name, values) pairs")
    sets = list(sets)
    for item in sets:
        if not (isinstance(item, (tuple, list)) and len(item) == 2 and isinstance(item[0], str)):
            raise HapjaxError(f"sets: {item!r} is not a (name, values) pair (or pass a mapping name -> values)")
    if design is not None and sets:
        raise HapjaxError("--design and --set exclude each other (put every varied parameter "
                          "in the design's columns)")
    for name, raw in sets:
        if name in seen:
            raise HapjaxError(f"parameter {name!r} is set twice (give all its values in one --set)")
        seen.add(name)
        axes.append((name, parse_values(name, raw, study)))
    if design is not None:
        names, rows = parse_design(design, study)
        product = product_axes(names, rows)
        if product is not None:
            axes, design = product, None
        else:
            design = (tuple(names), tuple(rows))
    scenarios = _scenario_entries(study, scenarios)
    if materials is not None and not isinstance(materials, (str, os.PathLike)):
        raise HapjaxError(f"materials={materials!r} must be a file path")
    outputs = tuple(OUTPUTS if outputs is None else outputs)
    bad = [o for o in outputs if o not in OUTPUTS]
    if bad:
        raise HapjaxError(f"outputs={list(outputs)!r}: {bad[0]!r} is not an output "
                          f"(allowed: {', '.join(OUTPUTS)})")
    if horizon is not None:
        horizon = check_int("horizon", horizon, 1, int(PARAMS["max_touches"].high))
    return SweepSpec(study=study, trials=trials, axes=tuple(axes), scenarios=tuple(scenarios),
                     materials=None if materials is None else str(materials), seed=seed,
                     outputs=tuple(o for o in OUTPUTS if o in outputs or o == "results"),
                     horizon=horizon, design=design, streams=streams)



def _scenario_entries(study: str, scenarios) -> tuple:
    """A sweep's scenarios as `scenario_entry` values (str or ScenarioEntry), none for confusion."""
    from hapjax.model.scenarios import Scenario, describe_entry, scenario_entry

    if isinstance(scenarios, str):
        scenarios = [x.strip() for x in scenarios.split(",")] if scenarios.strip() else []  # 'I,II' 
    elif isinstance(scenarios, (os.PathLike, Scenario, dict)):
        scenarios = [scenarios]
    if study == "confusion":
        if scenarios:
            raise HapjaxError(f"scenario={', '.join(describe_entry(s) for s in scenarios)}: the "
                              "confusion study takes no scenario (allowed only with study explore)")
        return ()
    if scenarios is None:
        scenarios = ["I"]
    if not isinstance(scenarios, (list, tuple)) or not scenarios:
        raise HapjaxError(f"scenarios={describe_entry(scenarios)} must be a non-empty list of I, II, III, "
                          "scenario files, study entries or Scenario objects")
    entries = tuple(scenario_entry(x) for x in scenarios)
    dup = [e for i, e in enumerate(entries) if e in entries[:i]]
    if dup:
        raise HapjaxError(f"scenarios: {describe_entry(dup[0])} is given twice")
    return entries


def list_params(width: int = 100) -> str:
    """The list printed by `hapjax sweep --list-params`: per parameter a line of name, kind,
    studies and default, then its meaning and allowed values indented, wrapped to `width`."""
    import textwrap

    rows = []
    for n, p in PARAMS.items():
        d = p.default
        if "confusion" in p.studies and n in STUDY_DEFAULTS["confusion"]:
            d = f"{p.default} (confusion: {STUDY_DEFAULTS['confusion'][n]})"
        rows.append((n, "static" if not p.traced else "traced", ",".join(p.studies), f"default {d}",
                     p.doc, p.allowed()))
    w = [max(len(r[i]) for r in rows) for i in range(3)]
    lines = ["traced parameters sweep without recompiling; each static value compiles its own kernel", ""]
    for r in rows:
        lines.append("  ".join(r[i].ljust(w[i]) for i in range(3)) + "  " + r[3])
        for text in (r[4], f"allowed: {r[5]}"):
            lines += textwrap.wrap(text, width, initial_indent="    ", subsequent_indent="      ",
                                   break_on_hyphens=False)
    return "\n".join(x.rstrip() for x in lines) + "\n"

