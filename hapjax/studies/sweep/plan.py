"""The layout of a sweep: settings, static groups (one compile each), items and chunks (`plan_sweep`)."""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np

from hapjax.engine.devices import device_count, padded
from hapjax.engine.streams import KEY_RULE
from hapjax.errors import HapjaxError
from hapjax.studies.sweep.design import design_sha256
from hapjax.studies.sweep.spec import (
    DEFAULT_CHUNK,
    DEFAULT_CHUNKS,
    DESIGN_ORDER,
    EXPLORE_FIELDS,
    SETTING_ORDER,
    SWEEP_FORMAT,
    SweepSpec,
    check_int,
    default_value,
    study_params,
)

# ============================================================================ plan

@dataclass
class Group:
    """Settings that share the static choices; one compiled kernel runs all their items."""

    key: tuple
    settings: np.ndarray          # (G,) setting indices, ascending
    first_chunk: int = 0
    n_chunks: int = 0


@dataclass
class Plan:
    """A laid-out sweep: settings, static groups, chunk boundaries, the resolved config."""

    spec: SweepSpec
    table: object
    scenarios: list                # Scenario per spec.scenarios (explore)
    scenario_names: list
    settings: list                 # per setting: {'scenario': i (explore), name: value, ...}
    values: dict                   # traced field -> (S,) array of per-setting values
    groups: list
    where: np.ndarray              # (S, 2) group index and position in its group
    per_setting: int               # items per setting (confusion: trials × materials)
    chunk: int                     # items per chunk (boundaries)
    pad: int                       # chunk shape on device (a multiple of n_devices)
    chunks: list                   # per chunk: (group, start, stop) in the group's items
    horizon: int
    n_samples: int                 # confusion: the compiled sample count
    n_devices: int = 1             # local devices each chunk is sharded over
    config: dict = field(default_factory=dict)

    @property
    def n_settings(self) -> int:
        return len(self.settings)

    @property
    def axis_names(self) -> list[str]:
        """The names the settings vary (product axes or design columns), results.csv's columns."""
        return self.spec.names

    def chunk_size(self, i: int) -> int:
        _, lo, hi = self.chunks[i]
        return hi - lo


def plan_sweep(spec: SweepSpec, chunk: int | None = DEFAULT_CHUNK, n_devices: int | None = None) -> Plan:
    """Load the inputs, lay out settings, groups and chunks, and resolve the config (no writes).

    Args:
      spec: a validated SweepSpec.
      chunk: items per chunk; memory follows it.
      n_devices: devices the chunk is sharded over (default: all local devices).
    """
    import hashlib

    from hapjax.model.materials import load_table

    chunk = check_int("chunk", DEFAULT_CHUNKS[spec.study] if chunk is None else chunk, 1)
    table = load_table(spec.materials)
    scenarios, names, files, given = [], [], {}, {}
    if spec.study == "explore":
        from hapjax.model.scenarios import load_entries

        # files' hashes and given starts/tasks go into the config: resume sees a changed map
        scenarios, names, files, given = load_entries(spec.scenarios, table)

    # settings: scenario-major, then the spec's rows (its product, or its design, in order)
    axes = list(spec.axes)
    swept = spec.names
    fixed = {n: default_value(n, spec.study) for n in study_params(spec.study) if n not in swept}
    rows = list(spec.rows())
    scen = range(len(scenarios)) if spec.study == "explore" else [None]
    settings = []
    for sc, row in itertools.product(scen, rows):
        st = {} if sc is None else {"scenario": sc}
        st.update(zip(swept, row))
        settings.append(st)
    full = [{**fixed, **s} for s in settings]

    max_t = max(int(f.get("max_touches", 1)) for f in full)
    if spec.study == "explore":
        horizon = spec.horizon or max_t
        if max_t > horizon:
            raise HapjaxError(f"max_touches={max_t} exceeds horizon={horizon}")
    else:
        horizon = 0
    n_samples = max(int(f.get("samples", 1)) for f in full) if spec.study == "confusion" else 0

    # traced values per setting, as the kernel's dtypes
    if spec.study == "explore":
        values = {}
        for fname in EXPLORE_FIELDS:
            dt = np.int32 if fname == "max_touches" else np.float32
            values[fname] = np.array([f[fname] for f in full], dt)
    else:
        values = {"noise": np.array([f["noise"] for f in full], np.float32),
                  "samples": np.array([f["samples"] for f in full], np.int32)}

    # static groups, in order of first appearance
    # `fill` is the older name of `reading`: whichever is swept names the group's reading
    if "fill" in swept and "reading" in swept:
        raise HapjaxError("sweep `reading` or `fill` (its older name), not both")
    rkey = "fill" if "fill" in swept else "reading"
    keys = [((s["scenario"], f[rkey], f["tie"], f["policy"]) if spec.study == "explore" else ())
            for s, f in zip(settings, full)]
    order: dict = {}
    for s, k in enumerate(keys):
        order.setdefault(k, []).append(s)
    groups = [Group(key=k, settings=np.asarray(v, np.int64)) for k, v in order.items()]
    where = np.zeros((len(settings), 2), np.int64)
    for g, grp in enumerate(groups):
        where[grp.settings, 0] = g
        where[grp.settings, 1] = np.arange(len(grp.settings))

    per = spec.trials * (table.n if spec.study == "confusion" else 1)
    biggest = max(len(g.settings) for g in groups) * per
    c = min(chunk, biggest)
    n_devices = device_count(n_devices)
    pad = padded(c, n_devices)
    chunks = []
    for g, grp in enumerate(groups):
        n = len(grp.settings) * per
        grp.first_chunk = len(chunks)
        for lo in range(0, n, c):
            chunks.append((g, lo, min(lo + c, n)))
        grp.n_chunks = len(chunks) - grp.first_chunk

    import hapjax

    config = {
        "format": SWEEP_FORMAT,
        "hapjax": hapjax.__version__,
        "study": spec.study,
        "scenarios": names if spec.study == "explore" else None,
        "materials": spec.materials or "default",
        "trials": spec.trials,
        "seed": spec.seed,
        "sweep": {n: list(v) for n, v in axes},
        "order": (["scenario"] if spec.study == "explore" else []) + list(swept),
        "fixed": fixed,
        "settings": len(settings),
        "setting_order": SETTING_ORDER,
        "streams": spec.streams,
        "keys": KEY_RULE[spec.study, spec.streams],
        "outputs": list(spec.outputs),
        "inputs_sha256": {"materials": hashlib.sha256(table.to_csv().encode()).hexdigest(),
                          **files},
    }
    if given:
        config["scenarios_given"] = given
    if spec.design is not None:
        del config["sweep"]
        config["design"] = {"columns": list(swept), "rows": len(rows),
                            "sha256": design_sha256(swept, rows)}
        config["setting_order"] = DESIGN_ORDER
    if spec.study == "explore":
        config["horizon"] = horizon
    else:
        del config["scenarios"]
        config["compiled_samples"] = n_samples
    return Plan(spec=spec, table=table, scenarios=scenarios, scenario_names=names,
                settings=settings, values=values, groups=groups, where=where, per_setting=per,
                chunk=c, pad=pad, chunks=chunks, horizon=horizon, n_samples=n_samples, n_devices=n_devices,
                config=config)



