"""Scenarios: ground-truth material maps, start voxels, task materials, benchmark path B.

Built-in scenarios I, II, III (SPEC "Scenarios") ship as YAML shape files in `hapjax/data/scenarios`;
users give their own as a YAML shape file or an integer `.npy` array of material numbers 1..N.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import jax
import numpy as np
from scipy import ndimage

from hapjax.errors import HapjaxError
from hapjax.model.materials import MaterialTable, default_table

BUILTIN = ("I", "II", "III")
AXES = {"x": 0, "y": 1, "z": 2}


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


def make_scenario(materials: np.ndarray, start, task, name: str = "custom",
                  n_materials: int = 10) -> Scenario:
    """Validate a ground-truth map (0-based material indices) and build a Scenario.

    Raises:
      HapjaxError: one material only, start off the grid, or no benchmark voxels.
    """
    m = np.asarray(materials)
    if m.ndim == 2:
        m = m[:, :, None]
    if m.ndim != 3:
        raise HapjaxError(f"scenario {name}: material map must have 3 dimensions X×Y×Z, got shape {m.shape}")
    if m.size == 0:
        raise HapjaxError(f"scenario {name}: empty material map, shape {m.shape}")
    if m.min() < 0 or m.max() >= n_materials:
        bad = m[(m < 0) | (m >= n_materials)].flat[0]
        raise HapjaxError(f"scenario {name}: material number {int(bad) + 1} is outside 1..{n_materials}")
    if len(np.unique(m)) < 2:
        raise HapjaxError(f"scenario {name}: only one material (M{int(m.flat[0]) + 1}) in the map; "
                          "a discontinuity needs two")
    start = np.asarray(start, dtype=np.int64).reshape(-1)
    if start.shape != (3,) or np.any(start < 0) or np.any(start >= np.array(m.shape)):
        raise HapjaxError(f"scenario {name}: start {tuple(int(s) for s in start)} is off the grid "
                          f"of shape {m.shape}")
    a, b = (int(t) for t in task)
    if a == b:
        raise HapjaxError(f"scenario {name}: task materials must differ, got M{a + 1},M{b + 1}")
    bench = benchmark_mask(m, a, b)
    if not bench.any():
        raise HapjaxError(f"scenario {name}: no benchmark voxels: no M{a + 1} voxel has a face "
                          f"neighbour of M{b + 1}")
    dist = ndimage.distance_transform_edt(~bench).astype(np.float32)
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
    m = np.full(shape, table.index(doc["background"]), np.int32)
    for reg in doc.get("regions") or []:
        if not isinstance(reg, dict) or "material" not in reg:
            raise HapjaxError(f"{source}: each region needs a 'material'")
        m[_region_mask(reg, shape, source)] = table.index(reg["material"])
    task = doc["task"]
    if isinstance(task, str):
        task = task.split(",")
    if len(task) != 2:
        raise HapjaxError(f"{source}: task={doc['task']!r} must name two materials")
    return make_scenario(m, doc["start"], [table.index(t) for t in task],
                         name=str(doc.get("name", Path(source).stem)), n_materials=table.n)


def load_scenario(spec: str, table: MaterialTable | None = None, start=None, task=None) -> Scenario:
    """A built-in scenario by name (I, II, III), a YAML shape file, or an integer .npy map.

    Args:
      spec: 'I', 'II', 'III' or a path.
      start, task: for .npy maps (required there): start voxel 'x,y,z' and task 'M8,M10';
        for YAML and built-ins they override the file's values.
    """
    import yaml

    table = table or default_table()
    if spec in BUILTIN:
        text = resources.files("hapjax.data").joinpath(f"scenarios/{spec}.yaml").read_text()
        doc = yaml.safe_load(text)
        source = f"scenario {spec}"
    else:
        p = Path(spec)
        if not p.exists():
            raise HapjaxError(f"scenario {spec!r}: not a built-in scenario ({', '.join(BUILTIN)}) "
                              "and no such file")
        if p.suffix.lower() == ".npy":
            return _scenario_from_npy(p, table, start, task)
        if p.suffix.lower() not in (".yaml", ".yml"):
            raise HapjaxError(f"scenario {spec!r}: unknown format {p.suffix!r} (allowed: .npy, .yaml)")
        try:
            doc = yaml.safe_load(p.read_text())
        except yaml.YAMLError as e:
            raise HapjaxError(f"scenario {spec!r}: unreadable YAML ({str(e).splitlines()[0]})") from None
        source = str(p)
    if isinstance(doc, dict):
        if start is not None:
            doc = {**doc, "start": parse_triple(start, "start")}
        if task is not None:
            doc = {**doc, "task": task}
    return scenario_from_dict(doc, table, source)


def parse_triple(raw, what: str):
    if isinstance(raw, (list, tuple)):
        parts = list(raw)
    else:
        parts = str(raw).split(",")
    try:
        vals = [int(p) for p in parts]
    except ValueError:
        raise HapjaxError(f"{what}={raw!r} must be three integers x,y,z") from None
    if len(vals) != 3:
        raise HapjaxError(f"{what}={raw!r} must be three integers x,y,z")
    return vals


def _scenario_from_npy(p: Path, table: MaterialTable, start, task) -> Scenario:
    try:
        arr = np.load(p, allow_pickle=False)
    except (OSError, ValueError) as e:
        raise HapjaxError(f"scenario {str(p)!r}: cannot be read as .npy ({e})") from None
    if not np.issubdtype(arr.dtype, np.integer):
        raise HapjaxError(f"scenario {str(p)!r}: dtype {arr.dtype} is not an integer type "
                          f"(material numbers 1..{table.n})")
    if arr.ndim != 3:
        raise HapjaxError(f"scenario {str(p)!r}: shape {arr.shape} is not X×Y×Z")
    if arr.size and (arr.min() < 1 or arr.max() > table.n):
        bad = arr[(arr < 1) | (arr > table.n)].flat[0]
        raise HapjaxError(f"scenario {str(p)!r}: value {int(bad)} is not a material number 1..{table.n}")
    if start is None:
        raise HapjaxError(f"scenario {str(p)!r}: a .npy scenario needs --start x,y,z")
    if task is None:
        raise HapjaxError(f"scenario {str(p)!r}: a .npy scenario needs --task Ma,Mb")
    names = task.split(",") if isinstance(task, str) else list(task)
    if len(names) != 2:
        raise HapjaxError(f"task={task!r} must name two materials, e.g. M8,M10")
    return make_scenario(arr.astype(np.int32) - 1, parse_triple(start, "start"),
                         [table.index(t) for t in names], name=p.stem, n_materials=table.n)


def builtin_scenarios(table: MaterialTable | None = None) -> dict[str, Scenario]:
    return {n: load_scenario(n, table) for n in BUILTIN}
