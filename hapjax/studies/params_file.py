"""Parameter files: one YAML mapping of `PARAMS` names that any command takes (`--params FILE`).

A parameter file sets the traced parameters of an exploration trial, its reading and its policy
(any name `hapjax sweep --list-params` lists for the explore study)::

    # best.yaml, as a fit writes it (hapjax.studies.fit)
    reading: nearest-decay          # a built-in name or FILE.py:NAME
    policy: pi_tar
    beta_S_b: 2.0
    u_sigma: 0.8

Every value is checked by `PARAMS[name].parse`, exactly as `--set` values are; names the file
does not give keep their defaults. Where a command also names a value (`--set`, a flag, a swept
name), that value wins over the file's. This module imports no JAX.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

from hapjax.errors import HapjaxError

#: The study a parameter file applies to (its names must be names of this study).
STUDY = "explore"


def _is_path(x) -> bool:
    return isinstance(x, (str, os.PathLike))


def parse_params(doc, where: str = "parameters") -> dict:
    """Validate a mapping name -> value into parsed values (in the mapping's order).

    Raises:
      HapjaxError: one line naming the key, the value and what is allowed.
    """
    from hapjax.model.settings import param_for

    if doc is None:
        return {}
    if not isinstance(doc, dict):
        raise HapjaxError(f"{where}: must be a mapping of parameter -> value "
                          "(see `hapjax sweep --list-params`)")
    out = {}
    for name, raw in doc.items():
        try:
            p = param_for(name, STUDY)
            if raw is None or isinstance(raw, (bool, list, tuple, dict)):
                raise HapjaxError(f"{name}={raw!r} is not a value (allowed: {p.allowed()})")
            out[name] = p.parse(raw)
        except HapjaxError as e:
            if not where:
                raise
            raise HapjaxError(f"{where}: {e}") from None
    if "fill" in out and "reading" in out and out["fill"] != out["reading"]:
        raise HapjaxError(f"{where + ': ' if where else ''}fill={out['fill']!r} and reading={out['reading']!r} "
                          "disagree (fill is the older name of reading)")
    return out


def yaml_loader():
    """A SafeLoader that reads `1:2:5` as a string, not as a YAML 1.1 base-60 number (parameter
    files and study files alike)."""
    import yaml

    class Loader(yaml.SafeLoader):
        pass

    Loader.yaml_implicit_resolvers = {
        ch: [(tag, re.compile(r"(?!.*:)(?:" + rx.pattern + ")", rx.flags)
              if tag in ("tag:yaml.org,2002:int", "tag:yaml.org,2002:float") else rx)
             for tag, rx in lst]
        for ch, lst in yaml.SafeLoader.yaml_implicit_resolvers.items()}
    return Loader



def read_yaml_file(path, where: str):
    """The YAML document in `path` (`yaml_loader`); an unreadable file or bad YAML is one
    HapjaxError line starting with `where` (parameter files and study files alike)."""
    import yaml

    try:
        text = Path(path).read_text()
    except OSError as e:
        raise HapjaxError(f"{where}: cannot be read ({e.strerror})") from None
    try:
        return yaml.load(text, Loader=yaml_loader())  # noqa: S506 - a SafeLoader subclass
    except yaml.YAMLError as e:
        raise HapjaxError(f"{where}: unreadable YAML ({' '.join(str(e).split())})") from None


def load_params(path) -> dict:
    """Read and validate a parameter file; a missing file, bad YAML, an unknown name or a bad
    value is one HapjaxError line."""
    where = f"parameter file {str(Path(path))!r}"
    doc = read_yaml_file(path, where)
    if doc is None:
        doc = {}
    return parse_params(doc, where)


def as_values(params) -> dict:
    """Parsed values from a parameter file path, a mapping, or None (no values)."""
    if params is None:
        return {}
    if _is_path(params):
        return load_params(params)
    if isinstance(params, dict):
        return parse_params(params)
    raise HapjaxError(f"params={params!r} must be a parameter file, a mapping or ExploreParams")


def parse_assignments(texts) -> dict:
    """`--set NAME=VALUE` options of a single run, each one value."""
    doc = {}
    for t in texts or ():
        name, sep, raw = str(t).partition("=")
        if not sep or not name.strip() or not raw.strip():
            raise HapjaxError(f"--set {t!r} must be NAME=VALUE (see `hapjax sweep --list-params`)")
        if name.strip() in doc:
            raise HapjaxError(f"--set {name.strip()!r} is given twice")
        doc[name.strip()] = raw.strip()
    return parse_params(doc, "--set")


def merge(*layers: dict) -> dict:
    """Parsed values of several layers, a later layer's value winning (`fill` and `reading`
    count as one name: a later one of either replaces an earlier one of both)."""
    out: dict = {}
    for layer in layers:
        for k, v in layer.items():
            if k in ("fill", "reading"):
                out.pop("fill", None)
                out.pop("reading", None)
            out[k] = v
    return out


def split(values: dict) -> tuple[dict, dict]:
    """(traced ExploreParams fields, static choices: reading / policy / tie) of parsed values."""
    from hapjax.model.settings import PARAMS

    traced = {k: v for k, v in values.items() if PARAMS[k].traced}
    static = {k: v for k, v in values.items() if not PARAMS[k].traced}
    if "fill" in static:
        static["reading"] = static.pop("fill")
    return traced, static


def explore_params(values: dict, base=None):
    """ExploreParams with the traced values set (over `base`, default ExploreParams())."""
    from hapjax.model.params import ExploreParams

    traced, _ = split(values)
    return (base or ExploreParams()).replace(**traced)


def sweep_inputs(values: dict, sets, design, study: str):
    """A sweep's `sets` and `design` with the file's values added for the names it does not vary.

    A value the sweep varies (a `--set` name or a design column) wins; the file's other values
    become one-value settings (a design gains them as constant columns), so results.csv lists
    them like any setting.

    Returns:
      (sets, design) for `make_spec`.
    """
    if not values:
        return sets, design
    if study != STUDY:
        raise HapjaxError(f"--params sets exploration parameters; the {study} study takes none")
    from hapjax.studies.sweep.design import parse_design

    sets = list(sets or ())
    if design is not None:
        names, rows = parse_design(design, study)
    else:
        names, rows = [n for n, _ in sets], None
    varied = set(names)
    if varied & {"fill", "reading"}:
        varied |= {"fill", "reading"}
    extra = {k: v for k, v in values.items() if k not in varied}
    if "fill" in extra and "reading" in extra:
        extra.pop("fill")
    if design is not None:
        return sets, (list(names) + list(extra), [tuple(r) + tuple(extra.values()) for r in rows])
    return sets + [(k, [v]) for k, v in extra.items()], None


def settings_with(values: dict, settings: dict, skip=()) -> dict:
    """A study file's `settings` with the file's values added for names it does not give
    (nor `skip`: the names a method varies)."""
    out = dict(settings or {})
    given = set(out) | set(skip)
    if given & {"fill", "reading"}:
        given |= {"fill", "reading"}
    for k, v in values.items():
        if k not in given:
            out[k] = v
    if "fill" in out and "reading" in out and "fill" not in (settings or {}) and "reading" not in (settings or {}):
        out.pop("fill")
    return out


def dump_params(values: dict, header: str = "") -> str:
    """A parameter file's text: `header` as comment lines, then one `name: value` per line
    (floats as Python's shortest round-trip repr, so `load_params` reads back the same values)."""
    import yaml

    lines = [f"# {h}".rstrip() for h in header.splitlines()] if header else []
    for k, v in values.items():
        text = repr(v) if isinstance(v, float) else yaml.safe_dump(v, default_style=None).strip()
        if text.endswith("\n..."):
            text = text[:-4].strip()
        lines.append(f"{k}: {text}")
    return "\n".join(lines) + "\n"
