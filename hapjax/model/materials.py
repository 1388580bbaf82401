"""Material table: names and the Gaussian parameters (μ_E, σ_E, μ_C, σ_C) of each material.

The table is a pytree whose four arrays are traced (so a study over tables compiles once) and
whose names are static. Loading and validation live here too, away from the jitted core.
"""

from __future__ import annotations

import csv
import io
import math
import re
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import jax
import numpy as np

from hapjax.errors import HapjaxError

#: The paper's ten materials, in the paper's order (M1 … M10).
MATERIAL_NAMES = (
    "acrylic", "brick", "copper", "damp sponge", "feather",
    "rough foam", "plush toy", "silicone", "soft foam", "wood",
)
COLUMNS = ("name", "mu_E", "sigma_E", "mu_C", "sigma_C")
NUMERIC = COLUMNS[1:]
DEFAULT_TABLE_RESOURCE = "materials.yaml"


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class MaterialTable:
    """Gaussian texture/compliance model of N materials.

    Attributes:
      mu_E, sigma_E, mu_C, sigma_C: float32 arrays of shape (N,).
      names: static tuple of N names (M1 … MN in order).
    """

    mu_E: jax.Array
    sigma_E: jax.Array
    mu_C: jax.Array
    sigma_C: jax.Array
    names: tuple = field(default=MATERIAL_NAMES, metadata=dict(static=True))

    @property
    def n(self) -> int:
        return len(self.names)

    def as_numpy(self) -> dict:
        return {k: np.asarray(getattr(self, k), dtype=np.float64) for k in NUMERIC}

    def to_csv(self, numbered: bool = False) -> str:
        """The table as CSV, `name,mu_E,sigma_E,mu_C,sigma_C`; `numbered` puts the material's
        number first (`material`: M1, M2, ...; the CSV reader accepts and checks it)."""
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow((NUMBER_COLUMN,) * numbered + COLUMNS)
        arr = {k: np.asarray(getattr(self, k), np.float32) for k in NUMERIC}
        for i, name in enumerate(self.names):
            w.writerow([f"M{i + 1}"] * numbered + [name] + [str(arr[k][i]) for k in NUMERIC])  # shortest float32
        return buf.getvalue()

    def index(self, name, what: str = "task material") -> int:
        """0-based index of a material given as its name, as 'M<k>' or as the number k (1-based).

        Material numbers are 1-based wherever a user writes them (M1 … MN, `.npy` maps, tasks);
        the index returned is 0-based, as in `Scenario.materials` and `Scenario.task`.
        """
        if isinstance(name, bool) or not isinstance(name, (str, int, np.integer)):
            raise HapjaxError(f"{what} {name!r} must be a name, M<k> or a number 1..{self.n}")
        key = str(name).strip()
        m = _MNAME.match(key)
        if m and 1 <= int(m.group(1)) <= self.n:
            return int(m.group(1)) - 1
        lowered = [n.lower() for n in self.names]
        if key.lower() in lowered:
            return lowered.index(key.lower())
        raise HapjaxError(
            f"{what} {name!r} is not in the material table "
            f"(allowed: M1..M{self.n}, 1..{self.n} or one of {', '.join(self.names)})"
        )


#: The fewest materials a table may have: a discontinuity and a task need two.
MIN_MATERIALS = 2
#: M<k> or k: the 1-based material number k, in a task or a shape file.
_MNAME = re.compile(r"^[Mm]?(\d+)$")


def make_table(rows: list[dict], expected_n: int | None = None, source: str = "table") -> MaterialTable:
    """Validate rows (dicts with the five columns) and build a table of N >= 2 materials.

    Names must be distinct (ignoring case: tasks name materials case-insensitively) and a name
    of the form M<k> or k (k in 1..N) must be the material's own number (M<k> and k in a task
    mean material k).
    `expected_n` asks for exactly that many (None: any N >= 2).

    Raises:
      HapjaxError naming the field and the value for any problem.
    """
    if not isinstance(rows, list):
        raise HapjaxError(f"{source}: expected a list of materials, got {type(rows).__name__}")
    if expected_n is not None and len(rows) != expected_n:
        raise HapjaxError(f"{source}: expected {expected_n} materials, found {len(rows)}")
    if len(rows) < MIN_MATERIALS:
        raise HapjaxError(f"{source}: at least {MIN_MATERIALS} materials are needed, found {len(rows)}")
    names = []
    vals = {k: [] for k in NUMERIC}
    for i, row in enumerate(rows):
        if not isinstance(row, dict):
            raise HapjaxError(f"{source}: material {i + 1} is not a mapping of {', '.join(COLUMNS)}")
        keys = set(row)
        missing = [c for c in COLUMNS if c not in keys]
        extra = sorted(k for k in keys if k not in COLUMNS)
        if missing:
            raise HapjaxError(f"{source}: material {i + 1}: missing column {missing[0]!r} (columns: {', '.join(COLUMNS)})")
        if extra:
            raise HapjaxError(f"{source}: material {i + 1}: unknown column {extra[0]!r} (columns: {', '.join(COLUMNS)})")
        name = str(row["name"]).strip()
        if not name:
            raise HapjaxError(f"{source}: material {i + 1}: empty name")
        if name.lower() in (n.lower() for n in names):
            raise HapjaxError(f"{source}: material {i + 1}: duplicate name {name!r}")
        m = _MNAME.match(name)
        if m and int(m.group(1)) != i + 1 and 1 <= int(m.group(1)) <= len(rows):
            raise HapjaxError(f"{source}: material {i + 1}: name {name!r} would mean material "
                              f"{int(m.group(1))} in a task; use M{i + 1} or another name")
        names.append(name)
        for k in NUMERIC:
            raw = row[k]
            try:
                x = float(raw)
            except (TypeError, ValueError):
                raise HapjaxError(f"{source}: material {name!r}: {k}={raw!r} is not a number") from None
            if not math.isfinite(x):
                raise HapjaxError(f"{source}: material {name!r}: {k}={raw!r} is not finite")
            if k.startswith("sigma") and x <= 0:
                raise HapjaxError(f"{source}: material {name!r}: {k}={raw!r} must be > 0")
            vals[k].append(x)
    # converted by NumPy and put on the device as they are: no one-op XLA program to compile
    return MaterialTable(**{k: jax.device_put(np.asarray(v, np.float32)) for k, v in vals.items()},
                         names=tuple(names))


#: The optional first column of a CSV table: the material's number, M1 ... MN in row order.
NUMBER_COLUMN = "material"


def _rows_from_csv(text: str, source: str) -> list[dict]:
    reader = csv.reader(io.StringIO(text))
    lines = [r for r in reader if r and any(c.strip() for c in r)]
    if not lines:
        raise HapjaxError(f"{source}: empty table")
    header = [h.strip() for h in lines[0]]
    if header and header[0] == NUMBER_COLUMN:
        for j, r in enumerate(lines[1:]):
            if r[0].strip() != f"M{j + 1}":
                raise HapjaxError(f"{source}: line {j + 2}: material {r[0].strip()!r}, expected 'M{j + 1}' "
                                  "(rows in material order)")
        header, lines = header[1:], [r[1:] for r in lines]
    missing = [c for c in COLUMNS if c not in header]
    extra = [h for h in header if h not in COLUMNS]
    if missing:
        raise HapjaxError(f"{source}: missing column {missing[0]!r} (columns: {', '.join(COLUMNS)})")
    if extra:
        raise HapjaxError(f"{source}: unknown column {extra[0]!r} (columns: {', '.join(COLUMNS)})")
    rows = []
    for j, r in enumerate(lines[1:]):
        if len(r) != len(header):
            raise HapjaxError(f"{source}: line {j + 2}: {len(r)} fields, expected {len(header)}")
        rows.append({h: v.strip() for h, v in zip(header, r)})
    return rows


def _rows_from_yaml(text: str, source: str) -> tuple[list[dict], dict]:
    import yaml

    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as e:
        raise HapjaxError(f"{source}: unreadable YAML ({str(e).splitlines()[0]})") from None
    meta = {}
    if isinstance(doc, dict):
        if "materials" not in doc:
            raise HapjaxError(f"{source}: missing key 'materials' (a list of {', '.join(COLUMNS)})")
        meta = {k: v for k, v in doc.items() if k != "materials"}
        doc = doc["materials"]
    if not isinstance(doc, list):
        raise HapjaxError(f"{source}: 'materials' must be a list of mappings with {', '.join(COLUMNS)}")
    return doc, meta


def load_table(path: str | Path | None = None, expected_n: int | None = None) -> MaterialTable:
    """Load a material table of N >= 2 materials from YAML (.yaml/.yml) or CSV; None loads the
    shipped default (the paper's ten). `expected_n`: require exactly that many."""
    if path is None:
        text = resources.files("hapjax.data").joinpath(DEFAULT_TABLE_RESOURCE).read_text()
        rows, _ = _rows_from_yaml(text, "default table")
        return make_table(rows, expected_n, "default table")
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as e:
        raise HapjaxError(f"materials file {str(p)!r}: cannot be read ({e.strerror})") from None
    if p.suffix.lower() in (".yaml", ".yml"):
        rows, _ = _rows_from_yaml(text, str(p))
    elif p.suffix.lower() == ".csv":
        rows = _rows_from_csv(text, str(p))
    else:
        raise HapjaxError(f"materials file {str(p)!r}: unknown format {p.suffix!r} (allowed: .yaml, .yml, .csv)")
    return make_table(rows, expected_n, str(p))


def default_table_metadata() -> dict:
    """The provenance block stored with the shipped default table (how it was fitted, residual)."""
    text = resources.files("hapjax.data").joinpath(DEFAULT_TABLE_RESOURCE).read_text()
    _, meta = _rows_from_yaml(text, "default table")
    return meta


def default_table() -> MaterialTable:
    return load_table(None)
