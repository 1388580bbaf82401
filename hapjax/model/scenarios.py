"""Scenarios: ground-truth material maps, start voxels, task materials, benchmark path B.

Built-in scenarios I, II, III (SPEC "Scenarios") ship as YAML shape files in `hapjax/data/scenarios`;
users give their own as a YAML shape file, an integer `.npy` array of material numbers 1..N, or a
`Scenario` built in Python.

Numbering: wherever a user writes a material (a `.npy` map, `--task`, `task:` in a shape file or
a study, `make_scenario`'s task as a string) it is the paper's 1-based number, `M8` or `8`, or
its name. The `Scenario`'s arrays hold 0-based indices (M1 is 0, M8 silicone 7, M10 wood 9), and
so does `make_scenario`, which builds one from such arrays: its `materials` map, and its task when
given as integers. To build a scenario from a 1-based map in Python, call
`load_scenario(array, start=..., task=...)`, as an `.npy` file would. Voxel coordinates (`start`)
are 0-based everywhere.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import os
import re
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import jax
import numpy as np

from hapjax.errors import HapjaxError
from hapjax.model.distance import distance_to
from hapjax.model.materials import MATERIAL_NAMES, MaterialTable, default_table

BUILTIN = ("I", "II", "III")
AXES = {"x": 0, "y": 1, "z": 2}
_NUMBER = re.compile(r"^[Mm]?(\d+)$")     # M<k> or k: the 1-based material number k


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class Scenario:
    """A scenario as traced arrays; `name` is static.

    Attributes:
      materials: (X, Y, Z) int32 ground truth, 0-based material indices.
      start: (3,) int32 start voxel v_0.
      task: (2,) int32 task materials (a, b), 0-based (a: Ω → 1, b: Ω → 0).
      benchmark: (X, Y, Z) bool, the benchmark path B.
      dist_benchmark: (X, Y, Z) float32, min_b ‖v − b‖ for every voxel (the summand of Γ).
      n_benchmark: int32 |B|.
    """

    materials: jax.Array
    start: jax.Array
    task: jax.Array
    benchmark: jax.Array
    dist_benchmark: jax.Array
    n_benchmark: jax.Array
    name: str = field(default="custom", metadata=dict(static=True))

    @property
    def shape(self) -> tuple[int, int, int]:
        return tuple(self.materials.shape)


def benchmark_mask(materials: np.ndarray, a: int, b: int) -> np.ndarray:
    """B: every voxel of material a or b with a face neighbour of the other one (SPEC)."""
    m = np.asarray(materials)
    out = np.zeros(m.shape, bool)
    for ax in range(3):
        if m.shape[ax] < 2:
            continue
        lo = [slice(None)] * 3
        hi = [slice(None)] * 3
        lo[ax] = slice(0, -1)
        hi[ax] = slice(1, None)
        x, y = m[tuple(lo)], m[tuple(hi)]
        pair = ((x == a) & (y == b)) | ((x == b) & (y == a))
        out[tuple(lo)] |= pair
        out[tuple(hi)] |= pair
    return out


def task_indices(task, table: MaterialTable | None = None, *, ints: str = "1-based",
                 n_materials: int | None = None, what: str = "task") -> tuple[int, int]:
    """0-based indices (a, b) of two task materials.

    Args:
      task: 'a,b' or two items; a string item is a name, 'M<k>' or a number k (1-based); an
        integer item is a 1-based number k (`ints='1-based'`: files and the CLI) or a 0-based index
        (`ints='0-based'`: `make_scenario`, like `Scenario.task`).
      table: resolves names (default: the shipped table).
      n_materials: N when no table is given (the range of numbers).

    Raises:
      HapjaxError: not two materials, unknown, out of range, or the same one twice.
    """
    items = pair(task, what)
    n = table.n if table is not None else (n_materials or len(MATERIAL_NAMES))
    out = []
    for t in items:
        if isinstance(t, (int, np.integer)):
            k = int(t) + (1 if ints == "0-based" else 0)
            if not 1 <= k <= n:
                allowed = f"0-based indices 0..{n - 1}" if ints == "0-based" else f"1..{n}"
                raise HapjaxError(f"{what} material {int(t)} is out of range (allowed: {allowed}, "
                                  f"M1..M{n} or a name)")
            out.append(k - 1)
        elif table is not None:
            out.append(table.index(t, what=f"{what} material"))
        elif _NUMBER.match(t.strip()):
            k = int(_NUMBER.match(t.strip()).group(1))
            if not 1 <= k <= n:
                raise HapjaxError(f"{what} material {t!r} is out of range (allowed: M1..M{n}, 1..{n})")
            out.append(k - 1)
        elif n != len(MATERIAL_NAMES):
            raise HapjaxError(f"{what} material {t!r}: pass table= to name the materials of a "
                              f"{n}-material map")
        else:
            out.append(default_table().index(t, what=f"{what} material"))
    a, b = out
    if a == b:
        raise HapjaxError(f"{what} materials must differ, got M{a + 1},M{b + 1}")
    return a, b


def _items(raw, message: str) -> list:
    """The items of 'a,b,…', a list or tuple, or a 1-D array; else HapjaxError(message)."""
    if isinstance(raw, str):
        return [t.strip() for t in raw.split(",")]
    if isinstance(raw, (list, tuple)):
        return list(raw)
    if hasattr(raw, "shape") and len(raw.shape) == 1:   # a NumPy or JAX array
        return list(np.asarray(raw))
    raise HapjaxError(message)


def pair(task, what: str = "task") -> tuple:
    """Two task materials as written: 'a,b' or a sequence of two (not resolved)."""
    items = _items(task, f"{what}={_short(task)} must name two materials, e.g. M8,M10")
    if len(items) != 2 or any(isinstance(t, str) and not t for t in items):
        raise HapjaxError(f"{what}={_short(task)} must name two materials, e.g. M8,M10")
    for t in items:
        if isinstance(t, (bool, np.bool_)) or not isinstance(t, (str, int, np.integer)):
            raise HapjaxError(f"{what}={_short(task)} must name two materials, e.g. M8,M10")
    return tuple(items)


def _short(x, limit: int = 60) -> str:
    """repr(x) cut to one short line (an error names a value, never dumps an array)."""
    r = " ".join(repr(x).split())
    return r if len(r) <= limit else r[:limit - 1] + "…"


def make_scenario(materials: np.ndarray, start, task, name: str = "custom",
                  n_materials: int | None = None, table: MaterialTable | None = None) -> Scenario:
    """Validate a ground-truth map of 0-based material indices and build a Scenario.

    0-based, as the Scenario's own arrays: M1 is 0, M8 (silicone) 7, M10 (wood) 9. A map of the
    material numbers 1..N (as in an `.npy` file) goes through `load_scenario(array, start=...,
    task=...)` instead.

    Args:
      materials: (X, Y, Z) or (X, Y) integer map, 0-based material indices 0..N-1.
      start: start voxel (x, y, z), 0-based coordinates; a sequence or 'x,y,z'.
      task: the two task materials (a: Ω → 1, b: Ω → 0): names, 'M<k>' or number strings
        (1-based, as on the command line; also 'a,b' in one string), or integers, taken as
        0-based indices like `materials`.
      name: the scenario's name in outputs.
      n_materials: N (default: the table's, else 10).
      table: the material table that names in `task` refer to (default: the shipped table).

    Raises:
      HapjaxError: a bad map, start or task, one material only, or no benchmark voxels.
    """
    if table is not None and n_materials is not None and n_materials != table.n:
        raise HapjaxError(f"scenario {name}: n_materials={n_materials} but the table has {table.n}")
    n = table.n if table is not None else (n_materials or len(MATERIAL_NAMES))
    try:
        m = np.asarray(materials)
    except (TypeError, ValueError):
        raise HapjaxError(f"scenario {name}: the material map is not an array") from None
    if not np.issubdtype(m.dtype, np.integer):
        raise HapjaxError(f"scenario {name}: material map dtype {m.dtype} is not an integer type "
                          f"(0-based material indices 0..{n - 1})")
    if m.ndim == 2:
        m = m[:, :, None]
    if m.ndim != 3:
        raise HapjaxError(f"scenario {name}: material map must have 3 dimensions X×Y×Z, got shape {m.shape}")
    if m.size == 0:
        raise HapjaxError(f"scenario {name}: empty material map, shape {m.shape}")
    if m.min() < 0 or m.max() >= n:
        bad = int(m[(m < 0) | (m >= n)].flat[0])
        raise HapjaxError(f"scenario {name}: value {bad} is not a 0-based material index 0..{n - 1} "
                          "(make_scenario takes 0-based indices, M1 is 0; for a map of material "
                          "numbers 1..N call load_scenario(array, start=, task=))")
    if len(np.unique(m)) < 2:
        raise HapjaxError(f"scenario {name}: only one material (M{int(m.flat[0]) + 1}) in the map; "
                          "a discontinuity needs two")
    start = np.asarray(parse_triple(start, "start"), np.int64)
    if np.any(start < 0) or np.any(start >= np.array(m.shape)):
        raise HapjaxError(f"scenario {name}: start {tuple(int(s) for s in start)} is off the grid "
                          f"of shape {m.shape} (0-based voxel coordinates)")
    try:
        a, b = task_indices(task, table, ints="0-based", n_materials=n)
    except HapjaxError as e:
        raise HapjaxError(f"scenario {name}: {e}") from None
    bench = benchmark_mask(m, a, b)
    if not bench.any():
        raise HapjaxError(f"scenario {name}: no benchmark voxels: no M{a + 1} voxel has a face "
                          f"neighbour of M{b + 1}")
    dist = distance_to(bench).astype(np.float32)
    # converted by NumPy and put on the device as they are: no one-op XLA program to compile
    put = jax.device_put
    return Scenario(materials=put(np.asarray(m, np.int32)), start=put(np.asarray(start, np.int32)),
                    task=put(np.asarray([a, b], np.int32)), benchmark=put(np.asarray(bench, bool)),
                    dist_benchmark=put(np.asarray(dist, np.float32)),
                    n_benchmark=put(np.asarray(bench.sum(), np.int32)), name=name)


def _coord_grids(shape):
    return np.meshgrid(*(np.arange(s) for s in shape), indexing="ij")


def _region_mask(region: dict, shape, source: str) -> np.ndarray:
    g = _coord_grids(shape)
    kinds = [k for k in ("halfspace", "polynomial", "sphere") if k in region]
    if len(kinds) != 1:
        raise HapjaxError(f"{source}: each region needs exactly one of halfspace, polynomial, sphere; got {sorted(region)}")
    kind = kinds[0]
    spec = region[kind]
    try:
        if kind == "halfspace":
            ax = AXES[spec["axis"]]
            return g[ax] < float(spec["below"])
        if kind == "polynomial":
            # coord_axis < base + round(Σ_k c_k ((of − center) / scale)^k)
            ax, of = AXES[spec["axis"]], AXES[spec["of"]]
            t = (g[of] - float(spec.get("center", 0.0))) / float(spec.get("scale", 1.0))
            poly = sum(float(c) * t ** k for k, c in enumerate(spec["coeffs"]))
            return g[ax] < float(spec.get("base", 0.0)) + np.round(poly)
        if kind == "sphere":
            c = [float(x) for x in spec["center"]]
            r = float(spec["radius"])
            return sum((gi - ci) ** 2 for gi, ci in zip(g, c)) <= r * r
    except (KeyError, TypeError, ValueError) as e:
        raise HapjaxError(f"{source}: bad {kind} region {spec!r} ({type(e).__name__}: {e})") from None
    raise AssertionError(kind)


def scenario_from_dict(doc: dict, table: MaterialTable, source: str) -> Scenario:
    """Build a scenario from the YAML shape language (see `hapjax/data/scenarios/I.yaml`)."""
    if not isinstance(doc, dict):
        raise HapjaxError(f"{source}: a scenario file must be a mapping")
    for k in ("shape", "start", "task", "background"):
        if k not in doc:
            raise HapjaxError(f"{source}: missing key {k!r}")
    try:
        shape = tuple(int(s) for s in doc["shape"])
    except (TypeError, ValueError):
        raise HapjaxError(f"{source}: shape={doc['shape']!r} must be three integers") from None
    if len(shape) != 3 or min(shape) < 1:
        raise HapjaxError(f"{source}: shape={doc['shape']!r} must be three integers ≥ 1")
    try:
        m = np.full(shape, table.index(doc["background"], what="background material"), np.int32)
        for reg in doc.get("regions") or []:
            if not isinstance(reg, dict) or "material" not in reg:
                raise HapjaxError("each region needs a 'material'")
            m[_region_mask(reg, shape, source)] = table.index(reg["material"], what="region material")
        task = task_indices(doc["task"], table)
    except HapjaxError as e:
        raise HapjaxError(e if str(e).startswith(source) else f"{source}: {e}") from None
    return make_scenario(m, doc["start"], task, name=str(doc.get("name", Path(source).stem)), table=table)


def load_scenario(spec, table: MaterialTable | None = None, start=None, task=None,
                  name: str | None = None) -> Scenario:
    """A scenario from a built-in name, a file, a 1-based array or a Scenario.

    Args:
      spec: 'I', 'II', 'III'; a YAML shape file or an integer `.npy` map of material numbers
        1..N (a path); such a map as a NumPy array; or a `Scenario` (returned as it is unless
        start or task is given).
      start: start voxel 'x,y,z' or (x, y, z), 0-based; required for `.npy` maps and arrays,
        for the others it overrides the scenario's own.
      task: two materials 'M8,M10', 'silicone,wood', '8,10' or a pair of those (1-based numbers);
        required for `.npy` maps and arrays, for the others it overrides the scenario's own.
      name: the scenario's name in outputs (default: the built-in's, the file's, the object's).
    """
    import yaml

    table = table or default_table()
    sc = None
    if isinstance(spec, Scenario):
        sc = spec
        top = int(np.max(np.asarray(sc.materials)))
        if top >= table.n:
            raise HapjaxError(f"scenario {sc.name!r}: material M{top + 1} is not in the "
                              f"{table.n}-material table")
        if start is not None or task is not None:
            sc = make_scenario(np.asarray(sc.materials), sc.start if start is None else start,
                               sc.task if task is None else _task_from_user(task, table, sc.name),
                               name=sc.name, table=table)
    elif isinstance(spec, np.ndarray):
        sc = _scenario_from_array(spec, table, start, task, "custom", "custom", "a map of material numbers")
    elif not isinstance(spec, (str, os.PathLike)):
        raise HapjaxError(f"scenario {_short(spec)}: not a scenario (allowed: {', '.join(BUILTIN)}, "
                          "a .npy or YAML file, a 1-based array or a Scenario)")
    elif str(spec) in BUILTIN:
        spec = str(spec)
        text = resources.files("hapjax.data").joinpath(f"scenarios/{spec}.yaml").read_text()
        doc = yaml.safe_load(text)
        source = f"scenario {spec}"
    else:
        p = Path(spec)
        if not p.is_file():
            raise HapjaxError(f"scenario {str(spec)!r}: not a built-in scenario ({', '.join(BUILTIN)}) "
                              "and no such file")
        if p.suffix.lower() == ".npy":
            sc = _scenario_from_npy(p, table, start, task)
        elif p.suffix.lower() not in (".yaml", ".yml"):
            raise HapjaxError(f"scenario {str(spec)!r}: unknown format {p.suffix!r} (allowed: .npy, .yaml)")
        else:
            try:
                doc = yaml.safe_load(p.read_text())
            except yaml.YAMLError as e:
                raise HapjaxError(f"scenario {str(spec)!r}: unreadable YAML ({str(e).splitlines()[0]})") from None
            except (OSError, UnicodeDecodeError) as e:
                raise HapjaxError(f"scenario {str(spec)!r}: cannot be read ({e})") from None
            source = str(p)
    if sc is None:
        if isinstance(doc, dict):
            if start is not None:
                doc = {**doc, "start": parse_triple(start, "start")}
            if task is not None:
                doc = {**doc, "task": list(pair(task))}
        sc = scenario_from_dict(doc, table, source)
    if name is not None:
        sc = dataclasses.replace(sc, name=str(name))
    return sc


def _task_from_user(task, table: MaterialTable, name: str):
    try:
        return task_indices(task, table)
    except HapjaxError as e:
        raise HapjaxError(f"scenario {name}: {e}") from None


def parse_triple(raw, what: str = "start") -> list[int]:
    """Three integers x,y,z from 'x,y,z' or a sequence (0-based voxel coordinates)."""
    msg = f"{what}={_short(raw)} must be three integers x,y,z (0-based voxel coordinates)"
    parts = _items(raw, msg)
    vals = []
    for p in parts:
        if isinstance(p, (bool, np.bool_)):
            raise HapjaxError(msg)
        try:
            f = float(p)
        except (TypeError, ValueError):
            raise HapjaxError(msg) from None
        if not f.is_integer():
            raise HapjaxError(msg)
        vals.append(int(f))
    if len(vals) != 3:
        raise HapjaxError(msg)
    return vals


def _scenario_from_npy(p: Path, table: MaterialTable, start, task) -> Scenario:
    try:
        with open(p, "rb") as f:
            magic = f.read(6)
    except OSError as e:
        raise HapjaxError(f"scenario {str(p)!r}: cannot be read ({e.strerror or e})") from None
    if magic != b"\x93NUMPY":
        raise HapjaxError(f"scenario {str(p)!r} is not a NumPy .npy file (no .npy header); "
                          "write the integer map with numpy.save")
    try:
        arr = np.load(p, allow_pickle=False)
    except (OSError, ValueError) as e:
        raise HapjaxError(f"scenario {str(p)!r}: cannot be read as .npy ({' '.join(str(e).split())})") from None
    return _scenario_from_array(arr, table, start, task, p.stem, repr(str(p)), "a .npy map")


def _scenario_from_array(arr: np.ndarray, table: MaterialTable, start, task, name: str,
                         label: str, kind: str) -> Scenario:
    """A map of 1-based material numbers 1..N (an `.npy` file's), with its start and task."""
    if not np.issubdtype(arr.dtype, np.integer):
        raise HapjaxError(f"scenario {label}: dtype {arr.dtype} is not an integer type "
                          f"(material numbers 1..{table.n})")
    if arr.ndim != 3:
        raise HapjaxError(f"scenario {label}: shape {arr.shape} is not X×Y×Z")
    if arr.size and (arr.min() < 1 or arr.max() > table.n):
        bad = arr[(arr < 1) | (arr > table.n)].flat[0]
        raise HapjaxError(f"scenario {label}: value {int(bad)} is not a material number 1..{table.n} "
                          "(maps number materials from 1, M1 is 1)")
    if start is None:
        raise HapjaxError(f"scenario {label}: {kind} needs a start voxel (--start x,y,z, "
                          "or start: in a study's scenario entry)")
    if task is None:
        raise HapjaxError(f"scenario {label}: {kind} needs its task materials (--task Ma,Mb, "
                          "or task: in a study's scenario entry)")
    return make_scenario(arr.astype(np.int32) - 1, parse_triple(start, "start"),
                         _task_from_user(task, table, name), name=name, table=table)


def builtin_scenarios(table: MaterialTable | None = None) -> dict[str, Scenario]:
    return {n: load_scenario(n, table) for n in BUILTIN}


# ============================================================================ sweep entries

ENTRY_KEYS = ("scenario", "start", "task", "name")


def scenario_sha256(sc: Scenario) -> str:
    """A stable identity of a scenario's content: sha256 of its map (shape and 0-based indices),
    start and task; the name and the derived benchmark arrays are left out."""
    h = hashlib.sha256(b"hapjax-scenario/1")
    m = np.ascontiguousarray(np.asarray(sc.materials), np.int32)
    h.update(np.asarray(m.shape, np.int64).tobytes())
    h.update(m.tobytes())
    h.update(np.asarray(sc.start, np.int32).tobytes())
    h.update(np.asarray(sc.task, np.int32).tobytes())
    return h.hexdigest()


@dataclass(frozen=True, eq=False)
class ScenarioEntry:
    """One scenario of a sweep or study with what was given beside it (no file read yet).

    Attributes:
      source: a built-in name or a file path (str), or a `Scenario` given from Python.
      start: (x, y, z), 0-based, or None (the scenario's own; required for `.npy` maps).
      task: the two materials as written ('M8', 'silicone', '8': 1-based) or None.
      name: the name in outputs, or None (the built-in's, the file's, the object's).

    Entries compare by content: a Scenario source by `scenario_sha256`, so a rerun with an equal
    object is the same sweep (resume) and a changed one is not.
    """

    source: object
    start: tuple | None = None
    task: tuple | None = None
    name: str | None = None

    @functools.cached_property
    def identity(self) -> tuple:
        src = self.source
        if isinstance(src, Scenario):
            src = ("object", src.name, scenario_sha256(src))
        return (src, self.start, self.task, self.name)

    def __eq__(self, other):
        return isinstance(other, ScenarioEntry) and self.identity == other.identity

    def __hash__(self):
        return hash(self.identity)

    def __repr__(self) -> str:
        return f"ScenarioEntry({describe_entry(self)})"


def describe_entry(entry) -> str:
    """A short one-line label of a scenario entry for messages (never the arrays)."""
    if isinstance(entry, Scenario):
        return f"Scenario {entry.name!r} ({'×'.join(str(s) for s in entry.shape)})"
    if not isinstance(entry, ScenarioEntry):
        return _short(entry)
    parts = [describe_entry(entry.source) if isinstance(entry.source, Scenario) else repr(entry.source)]
    if entry.start is not None:
        parts.append(f"start {','.join(str(v) for v in entry.start)}")
    if entry.task is not None:
        parts.append(f"task {','.join(str(t) for t in entry.task)}")
    if entry.name is not None:
        parts.append(f"name {entry.name!r}")
    return parts[0] + (f" ({', '.join(parts[1:])})" if len(parts) > 1 else "")


def scenario_entry(raw, start=None, task=None):
    """Validate one scenario of a sweep without reading files.

    Args:
      raw: 'I', 'II', 'III' or a file path; a mapping {scenario, start, task, name} (a study
        file's entry); a `Scenario`; or a `ScenarioEntry`.
      start, task: given beside it (`--start`, `--task`), as for `load_scenario`.

    Returns:
      The path or name itself (a str) when nothing is given beside it, else a `ScenarioEntry`.
    """
    name = None
    if isinstance(raw, ScenarioEntry):
        start = raw.start if start is None else start
        task = raw.task if task is None else task
        raw, name = raw.source, raw.name
    elif isinstance(raw, dict):
        bad = [k for k in raw if k not in ENTRY_KEYS]
        if bad:
            raise HapjaxError(f"scenario entry: unknown key {_short(bad[0])} (allowed: {', '.join(ENTRY_KEYS)})")
        if "scenario" not in raw:
            raise HapjaxError(f"scenario entry {_short(raw)}: missing key 'scenario' (I, II, III or a file)")
        if isinstance(raw["scenario"], (dict, ScenarioEntry)):
            raise HapjaxError(f"scenario entry: scenario={_short(raw['scenario'])} must be I, II, III or a file")
        start = raw.get("start", start)
        task = raw.get("task", task)
        name = raw.get("name")
        raw = raw["scenario"]
    if isinstance(raw, os.PathLike):
        raw = os.fspath(raw)
    if isinstance(raw, str):
        raw = raw.strip()
        if not raw:
            raise HapjaxError("scenario '': empty (allowed: I, II, III or a .npy or YAML file)")
    elif not isinstance(raw, Scenario):
        raise HapjaxError(f"scenario {_short(raw)} is not a scenario (allowed: {', '.join(BUILTIN)}, a .npy "
                          "or YAML file, a mapping with scenario, start, task, or a Scenario)")
    if name is not None and (not isinstance(name, str) or not name.strip()):
        raise HapjaxError(f"scenario entry: name={_short(name)} must be a non-empty string")
    start = None if start is None else tuple(parse_triple(start, "start"))
    task = None if task is None else tuple(str(t).strip() for t in pair(task))
    if isinstance(raw, str) and start is None and task is None and name is None:
        return raw
    return ScenarioEntry(source=raw, start=start, task=task, name=name)


def load_entry(entry, table: MaterialTable | None = None) -> Scenario:
    """The Scenario of one entry (a `scenario_entry` value)."""
    if isinstance(entry, ScenarioEntry):
        return load_scenario(entry.source, table, start=entry.start, task=entry.task, name=entry.name)
    return load_scenario(entry, table)


def load_entries(entries, table: MaterialTable):
    """Build a sweep's scenarios from its entries (`scenario_entry`'s values).

    Returns:
      (scenarios, names, sha256, given): the Scenarios; their names in outputs (a built-in's own
      name, a file's or object's name); {'scenario PATH': sha256 of the file's bytes,
      'scenario NAME': `scenario_sha256` of a Scenario object}; and, for each entry with a start,
      task or name given or a Scenario object, {name: {'from', 'start', 'task'}} (the resolved
      start and the task as M<k>), which a sweep's config records so that resume sees them.
    """
    scenarios, names, sha, given = [], [], {}, {}
    for e in entries:
        sc = load_entry(e, table)
        if isinstance(e, str):
            name = e if e in BUILTIN else sc.name
            if e not in BUILTIN:
                sha[f"scenario {e}"] = hashlib.sha256(Path(e).read_bytes()).hexdigest()
        else:
            name = sc.name
            if isinstance(e.source, Scenario):
                sha[f"scenario {name}"] = scenario_sha256(sc)
                src = "a Scenario object"
            else:
                src = e.source
                if e.source not in BUILTIN:
                    sha[f"scenario {e.source}"] = hashlib.sha256(Path(e.source).read_bytes()).hexdigest()
            given[name] = {"from": src, "start": [int(v) for v in np.asarray(sc.start)],
                           "task": [f"M{int(t) + 1}" for t in np.asarray(sc.task)]}
        scenarios.append(sc)
        names.append(name)
    dup = [n for n in names if names.count(n) > 1]
    if dup:
        raise HapjaxError(f"scenarios: two scenarios share the name {dup[0]!r} (give one a name: "
                          "in its study entry, or rename its file)")
    return scenarios, names, sha, given
