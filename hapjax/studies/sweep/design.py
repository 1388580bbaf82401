"""Design points: an explicit list of settings (one row each) in place of the Cartesian product.

A design is a CSV file — a header of parameter names (any of `hapjax sweep --list-params` that
applies to the study), then one row per setting — or the same as a mapping name -> column or as
(names, rows). Every value is checked by the parameter's `Param.parse`, exactly as `--set`
values are; names not in the design keep their defaults.

`parse_design` returns (names, rows) of parsed values. `product_axes` recognises a design that
is a Cartesian product (every combination of its columns' distinct values, in
`itertools.product` order): `make_spec` stores such a design as that product, so it is the
same run, with byte-identical outputs, as the `--set` product it lists.
"""

from __future__ import annotations

import csv
import hashlib
import io
import itertools
import os
from pathlib import Path

from hapjax.errors import HapjaxError
from hapjax.model.settings import PARAMS, param_for

DESIGN_FILE = "design.csv"


def _check_names(names, study: str, where: str) -> list[str]:
    """The design's column names, each a parameter of `study`, none twice."""
    names = [str(n).strip() for n in names]
    if not names or any(not n for n in names):
        raise HapjaxError(f"{where}: the header must name one parameter per column "
                          "(see `hapjax sweep --list-params`)")
    seen = set()
    for n in names:
        if n in seen:
            raise HapjaxError(f"{where}: column {n!r} is given twice")
        seen.add(n)
        try:
            param_for(n, study)
        except HapjaxError as e:
            raise HapjaxError(f"{where}: {e}") from None
    return names


def _parse_rows(names: list[str], rows, where: str, first_line: int) -> list[tuple]:
    """Parse every value of every row with its parameter's `Param.parse`."""
    params = [PARAMS[n] for n in names]
    out = []
    for i, row in enumerate(rows):
        row = list(row)
        at = f"{where} {'line' if first_line else 'row'} {i + first_line if first_line else i}"
        if len(row) != len(names):
            raise HapjaxError(f"{at}: {len(row)} values for {len(names)} columns ({', '.join(names)})")
        vals = []
        for p, x in zip(params, row):
            if isinstance(x, bool) or isinstance(x, (list, tuple, dict)):
                raise HapjaxError(f"{at}: {p.name}={x!r} is not a value (allowed: {p.allowed()})")
            if isinstance(x, str):
                x = x.strip()
                if not x:
                    raise HapjaxError(f"{at}: {p.name} is empty (allowed: {p.allowed()})")
            try:
                vals.append(p.parse(x))
            except HapjaxError as e:
                raise HapjaxError(f"{at}: {e}") from None
        out.append(tuple(vals))
    if not out:
        raise HapjaxError(f"{where}: no settings (a header of parameter names, then one row "
                          "per setting)")
    return out


def read_design(path, study: str) -> tuple[list[str], list[tuple]]:
    """A design CSV file: header of names, one row per setting."""
    p = Path(path)
    where = f"design {str(p)!r}"
    try:
        text = p.read_text()
    except (OSError, UnicodeDecodeError) as e:
        raise HapjaxError(f"{where}: cannot be read ({getattr(e, 'strerror', None) or e})") from None
    lines = [r for r in csv.reader(io.StringIO(text))]
    # blank lines (csv gives []) carry nothing; line numbers stay those of the file
    numbered = [(i + 1, r) for i, r in enumerate(lines) if r and any(c.strip() for c in r)]
    if not numbered:
        raise HapjaxError(f"{where}: empty file (a header of parameter names, then one row per "
                          "setting)")
    names = _check_names(numbered[0][1], study, where)
    rows = []
    for line, r in numbered[1:]:
        rows.extend(_parse_rows(names, [r], where, line))
    if not rows:
        _parse_rows(names, [], where, 1)
    return names, rows


def parse_design(design, study: str) -> tuple[list[str], list[tuple]]:
    """Names and parsed rows of a design: a CSV path, a mapping name -> column, or (names, rows)."""
    if isinstance(design, (str, os.PathLike)):
        return read_design(design, study)
    where = "design"
    if isinstance(design, dict):
        names = _check_names(list(design), study, where)
        cols = [list(design[n]) if isinstance(design[n], (list, tuple)) or hasattr(design[n], "tolist")
                else [design[n]] for n in names]
        lens = {len(c) for c in cols}
        if len(lens) > 1:
            raise HapjaxError(f"{where}: columns of different lengths ({sorted(lens)})")
        return names, _parse_rows(names, zip(*cols), where, 0)
    try:
        names, rows = design
    except (TypeError, ValueError):
        raise HapjaxError(f"design={design!r} must be a CSV file, a mapping name -> values or "
                          "(names, rows)") from None
    names = _check_names(list(names), study, where)
    rows = rows.tolist() if hasattr(rows, "tolist") else list(rows)
    return names, _parse_rows(names, rows, where, 0)


def product_axes(names: list[str], rows: list[tuple]):
    """((name, values), ...) when `rows` is the itertools.product of its columns' distinct values
    (each in order of first appearance), else None."""
    axes = []
    for j, n in enumerate(names):
        vals = list(dict.fromkeys(r[j] for r in rows))
        axes.append((n, tuple(vals)))
    size = 1
    for _, v in axes:
        size *= len(v)
    if size != len(rows):
        return None
    if all(a == tuple(b) for a, b in zip(itertools.product(*(v for _, v in axes)), rows)):
        return tuple(axes)
    return None


def _field(v) -> str:
    return repr(v) if isinstance(v, float) else str(v)


def design_text(names, rows) -> str:
    """The design as CSV (floats as Python's shortest round-trip repr: read back exactly)."""
    from hapjax.engine.runner import csv_text

    return csv_text(names, rows, _field)


def design_sha256(names, rows) -> str:
    return hashlib.sha256(design_text(names, rows).encode()).hexdigest()


def write_design(path, names, rows) -> Path:
    """Write a design CSV atomically (read back by `read_design` to the same values)."""
    from hapjax.engine.runner import atomic_write_text

    atomic_write_text(path, design_text(names, rows))
    return Path(path)
