"""Sweeps: the Cartesian product of parameter values, run as one traced batch axis in chunks.

A sweep is a `SweepSpec` (study, scenarios, trials, seed, and the values of each swept name).
`plan_sweep` validates it completely — names, types, ranges, files — before anything is written,
and lays it out:

- **Settings.** The product is taken over the scenarios first (explore only), then over the
  swept names in the order given, the last one fastest (`itertools.product` order). Setting `s`
  is the index in that product; names not swept keep their defaults (`PARAMS`; the confusion
  study's λ defaults to 0.5 as in the paper's Table I).
- **Keys.** Explore: trial `t` of setting `s` uses `trial_keys(seed, [t], s)`, i.e.
  `fold_in(fold_in(key(seed), s), t)`. Confusion: `fold_in(fold_in(fold_in(key(seed), s), m), t)`
  for true material `m` (0-based). Keys depend on nothing else, so results do not depend on
  `--chunk`, the device count or resumption.
- **Groups.** Numeric parameters are traced: every numeric value × trial of a group is one item
  of a flat batch axis of `ExploreParams` leaves and keys. Static choices split the settings into
  groups, one compile each: explore groups by (scenario, fill, tie) — the scenario because
  `run_batch` takes one scenario (same-shape scenarios reuse the compile) — and every group
  shares one horizon, the largest `max_touches` of the sweep (`max_touches` itself stays traced:
  a trial stops at its own value). Confusion has one group, compiled for the largest `samples`
  of the sweep; a setting with fewer samples reports the first decisions of its trials, which do
  not depend on the number drawn after them.
- **Chunks.** Each group's items (setting-major, then material for confusion, then trial) are
  cut into chunks of `--chunk` items (fewer if the largest group is smaller). Every chunk is
  padded to one shape — a multiple of the local device count — sharded over a 1-D
  `Mesh(jax.local_devices(), ('batch',))`, run, and the padding dropped: one compile per group
  shape, the same numbers whatever the chunking.

`run_sweep` runs the chunks through `hapjax.runner` (atomic chunk files, manifest, resume) and
streams the outputs setting by setting, so memory follows the chunk, not the trial count:

- `results.csv`, one row per setting: `setting`, `scenario` (explore), the swept names, `trials`,
  then for explore `{gamma_per_l,gamma,l}_{mean,std,lo,hi}` (lo/hi: 95 % Student-t interval of
  the mean; std and interval empty for one trial) and `covered_{rate,lo,hi}` (95 % Wilson);
  for confusion `samples`, `decisions` (trials × materials), `rate`, `rate_lo`, `rate_hi` after
  the setting's `samples`, and `rate_k`, `rate_k_lo`, `rate_k_hi` after k = 1 … samples
  (average recognition rate over all materials, Wilson intervals; empty beyond `samples`).
- `trials/setting_{s:04d}.csv`: explore `scenario,trial,l,gamma,gamma_per_l,covered`;
  confusion `material,trial,decided_1,…` (1-based material numbers).
- `line.png` or `heatmap.png` (`hapjax.plots.sweep`).
"""

from __future__ import annotations

import csv
import dataclasses
import functools
import io
import itertools
import math
import os
import time
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np

from hapjax.devices import batch_mesh, device_count, padded, replicate, shard_batch
from hapjax.errors import HapjaxError
from hapjax.params import PARAMS, ExploreParams, Param

STUDIES = ("explore", "confusion")
OUTPUTS = ("results", "trials", "plot")
STUDY_DEFAULTS = {"confusion": {"noise": 0.5}}
#: Items per chunk by study: an exploration trial holds O(voxels × materials) state, a
#: confusion trial a few numbers (hapjax.confusion measured 2^15…2^17 as the sweet spot).
DEFAULT_CHUNKS = {"explore": 512, "confusion": 1 << 16}
DEFAULT_CHUNK = None    # None: the study's default
MAX_SEED = 2**31 - 1
SWEEP_FORMAT = "hapjax-sweep/1"
EXPLORE_FIELDS = tuple(f.name for f in fields(ExploreParams))
EXPLORE_COLUMNS = ("scenario", "trial", "l", "gamma", "gamma_per_l", "covered")
Z95 = 1.959963984540054

SETTING_ORDER = ("scenario (explore only), then the swept names in the order given; "
                 "the last name varies fastest (itertools.product)")
KEY_RULE = {"explore": "fold_in(fold_in(key(seed), setting), trial)",
            "confusion": "fold_in(fold_in(fold_in(key(seed), setting), material), trial)"}


# ============================================================================ parsing

def study_params(study: str) -> list[str]:
    """Names `study` accepts, in registry order."""
    return [n for n, p in PARAMS.items() if study in p.studies]


def default_value(name: str, study: str):
    return STUDY_DEFAULTS.get(study, {}).get(name, PARAMS[name].default)


def check_study(study) -> str:
    if study not in STUDIES:
        raise HapjaxError(f"study={study!r} is not a study (allowed: {', '.join(STUDIES)})")
    return study


def param_for(name, study: str) -> Param:
    """The registry entry of `name`, checked to apply to `study`."""
    if name not in PARAMS:
        raise HapjaxError(f"unknown parameter {name!r} (allowed: {', '.join(PARAMS)}; "
                          "see `hapjax sweep --list-params`)")
    p = PARAMS[name]
    if study not in p.studies:
        raise HapjaxError(f"parameter {name!r} does not apply to the {study} study "
                          f"(allowed for {study}: {', '.join(study_params(study))})")
    return p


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
      scenarios: scenario specs (built-in name or file), explore only.
      materials: material table file or None for the shipped table.
      seed: base seed of every key.
      outputs: which of 'results', 'trials', 'plot' to write (results always).
      horizon: scan length; None for the largest max_touches of the sweep.
    """

    study: str
    trials: int
    axes: tuple = ()
    scenarios: tuple = ("I",)
    materials: str | None = None
    seed: int = 0
    outputs: tuple = OUTPUTS
    horizon: int | None = None


def make_spec(study, trials, sets: Iterable[tuple[str, object]] = (), scenarios=None,
              materials=None, seed=0, outputs=None, horizon=None) -> SweepSpec:
    """Validate every field of a sweep and build its spec.

    Args:
      sets: (name, raw values) pairs, e.g. from `--set NAME=...` or a YAML mapping.
      scenarios: list of scenario specs (explore; default ['I']); must be None for confusion.
    """
    study = check_study(study)
    trials = check_int("trials", trials, 1)
    seed = check_int("seed", seed, 0, MAX_SEED)
    axes, seen = [], set()
    for name, raw in sets:
        if name in seen:
            raise HapjaxError(f"parameter {name!r} is set twice (give all its values in one --set)")
        seen.add(name)
        axes.append((name, parse_values(name, raw, study)))
    if study == "confusion":
        if scenarios:
            raise HapjaxError(f"scenario={list(scenarios)!r}: the confusion study takes no scenario "
                              "(allowed only with study explore)")
        scenarios = ()
    else:
        if scenarios is None:
            scenarios = ["I"]
        if isinstance(scenarios, str):
            scenarios = [s.strip() for s in scenarios.split(",")]
        if not scenarios or any(not isinstance(s, str) or not s for s in scenarios):
            raise HapjaxError(f"scenarios={scenarios!r} must be a list of I, II, III or scenario files")
        if len(set(scenarios)) != len(scenarios):
            raise HapjaxError(f"scenarios={list(scenarios)!r}: a scenario is given twice")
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
                     horizon=horizon)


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
        return [n for n, _ in self.spec.axes]

    def chunk_size(self, i: int) -> int:
        _, lo, hi = self.chunks[i]
        return hi - lo


def _sha256_file(path) -> str:
    import hashlib

    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def plan_sweep(spec: SweepSpec, chunk: int | None = DEFAULT_CHUNK, n_devices: int | None = None) -> Plan:
    """Load the inputs, lay out settings, groups and chunks, and resolve the config (no writes).

    Args:
      spec: a validated SweepSpec.
      chunk: items per chunk; memory follows it.
      n_devices: devices the chunk is sharded over (default: all local devices).
    """
    import hashlib

    from hapjax.materials import load_table

    chunk = check_int("chunk", DEFAULT_CHUNKS[spec.study] if chunk is None else chunk, 1)
    table = load_table(spec.materials)
    scenarios, names, files = [], [], {}
    if spec.study == "explore":
        from hapjax.scenarios import BUILTIN, load_scenario

        for sc in spec.scenarios:
            scenarios.append(load_scenario(sc, table))
            names.append(sc if sc in BUILTIN else scenarios[-1].name)
            if sc not in BUILTIN:
                files[sc] = _sha256_file(sc)
        if len(set(names)) != len(names):
            raise HapjaxError(f"scenarios={list(spec.scenarios)!r}: two scenarios share the name "
                              f"{[n for n in names if names.count(n) > 1][0]!r}")

    axes = list(spec.axes)
    dims = ([("scenario", tuple(range(len(scenarios))))] if spec.study == "explore" else []) + axes
    fixed = {n: default_value(n, spec.study) for n in study_params(spec.study)
             if n not in dict(axes)}
    settings = []
    for combo in itertools.product(*(vals for _, vals in dims)):
        settings.append(dict(zip((n for n, _ in dims), combo)))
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
    keys = [((s["scenario"], f["fill"], f["tie"]) if spec.study == "explore" else ())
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
        "order": [n for n, _ in dims],
        "fixed": fixed,
        "settings": len(settings),
        "setting_order": SETTING_ORDER,
        "keys": KEY_RULE[spec.study],
        "outputs": list(spec.outputs),
        "inputs_sha256": {"materials": hashlib.sha256(table.to_csv().encode()).hexdigest(),
                          **{f"scenario {k}": v for k, v in files.items()}},
    }
    if spec.study == "explore":
        config["horizon"] = horizon
    else:
        del config["scenarios"]
        config["compiled_samples"] = n_samples
    return Plan(spec=spec, table=table, scenarios=scenarios, scenario_names=names,
                settings=settings, values=values, groups=groups, where=where, per_setting=per,
                chunk=c, pad=pad, chunks=chunks, horizon=horizon, n_samples=n_samples, n_devices=n_devices,
                config=config)


# ============================================================================ compute

def _keys2(seed: int, a: np.ndarray, b: np.ndarray):
    """(B,) keys fold_in(fold_in(key(seed), a), b)."""
    import jax
    import jax.numpy as jnp

    return _folds()[0](jax.random.key(seed), jnp.asarray(a, jnp.uint32), jnp.asarray(b, jnp.uint32))


def _keys3(seed: int, a, b, c):
    """(B,) keys fold_in(fold_in(fold_in(key(seed), a), b), c)."""
    import jax
    import jax.numpy as jnp

    return _folds()[1](jax.random.key(seed), jnp.asarray(a, jnp.uint32), jnp.asarray(b, jnp.uint32),
                  jnp.asarray(c, jnp.uint32))


@functools.cache
def _folds():
    """Jitted batched fold_in chains, built on first use."""
    import jax

    f = jax.random.fold_in
    fold2 = jax.jit(jax.vmap(lambda k, a, b: f(f(k, a), b), in_axes=(None, 0, 0)))
    fold3 = jax.jit(jax.vmap(lambda k, a, b, c: f(f(f(k, a), b), c), in_axes=(None, 0, 0, 0)))
    return fold2, fold3


class Executor:
    """Runs chunks of a plan on the local devices (one compile per group shape)."""

    def __init__(self, plan: Plan):
        self.plan = plan
        self.mesh = batch_mesh(plan.n_devices)
        self.table = replicate(plan.table, self.mesh)
        # `Scenario.name` is static pytree data: blank it so same-shape scenarios share a compile
        self.scenarios = [replicate(dataclasses.replace(s, name=""), self.mesh)
                          for s in plan.scenarios]

    def items(self, i: int):
        """Setting, material and trial of every item of chunk i, padded to the device shape."""
        p = self.plan
        g, lo, hi = p.chunks[i]
        j = np.arange(lo, hi, dtype=np.int64)
        j = np.concatenate([j, np.full(p.pad - len(j), j[-1])])   # padding repeats the last item
        sid = p.groups[g].settings[j // p.per_setting]
        within = j % p.per_setting
        return g, hi - lo, sid, within // p.spec.trials, within % p.spec.trials

    def __call__(self, i: int) -> dict:
        return (self._explore if self.plan.spec.study == "explore" else self._confusion)(i)

    def _explore(self, i: int) -> dict:
        import jax.numpy as jnp

        from hapjax import explore
        from hapjax.params import ExploreConfig

        p = self.plan
        g, n, sid, _, t = self.items(i)
        sc, fill, tie = p.groups[g].key
        params = ExploreParams(**{f: jnp.asarray(p.values[f][sid]) for f in EXPLORE_FIELDS})
        keys = _keys2(p.spec.seed, sid, t)
        params, keys = shard_batch((params, keys), self.mesh)
        res = explore.run_batch(self.table, self.scenarios[sc], params, keys,
                                config=ExploreConfig(fill=fill, tie=tie, horizon=p.horizon),
                                mesh=self.mesh)
        return {"l": np.asarray(res.l, np.int32)[:n],
                "gamma": np.asarray(res.gamma, np.float32)[:n],
                "gamma_per_l": np.asarray(res.gamma_per_l, np.float32)[:n],
                "covered": np.asarray(res.covered, np.bool_)[:n]}

    def _confusion(self, i: int) -> dict:
        import jax.numpy as jnp

        from hapjax import confusion

        p = self.plan
        _, n, sid, m, t = self.items(i)
        noise = jnp.asarray(p.values["noise"][sid])
        mats = jnp.asarray(m, jnp.int32)
        keys = _keys3(p.spec.seed, sid, m, t)
        mats, noise, keys = shard_batch((mats, noise, keys), self.mesh)
        dec = confusion.classify_batch(self.table, mats, noise, keys, p.n_samples)
        return {"decided": np.asarray(dec, np.int32)[:n]}


# ============================================================================ outputs

class Moments:
    """Mean and std of a stream, summed in stream order (identical for any segmentation).

    Sums of x − x₀ and (x − x₀)² (x₀ the first value) are accumulated sequentially in float64
    with `np.cumsum`, so the result depends only on the values and their order.
    """

    def __init__(self):
        self.n, self.shift, self.s1, self.s2 = 0, None, 0.0, 0.0

    def add(self, x) -> None:
        x = np.asarray(x, np.float64).reshape(-1)
        if not x.size:
            return
        if self.shift is None:
            self.shift = float(x[0])
        d = x - self.shift
        self.s1 = float(np.cumsum(np.concatenate([[self.s1], d]))[-1])
        self.s2 = float(np.cumsum(np.concatenate([[self.s2], d * d]))[-1])
        self.n += x.size

    def mean(self) -> float:
        return self.shift + self.s1 / self.n

    def std(self) -> float | None:
        if self.n < 2:
            return None
        return math.sqrt(max(self.s2 - self.s1 * self.s1 / self.n, 0.0) / (self.n - 1))

    def interval(self) -> tuple[float | None, float | None]:
        """95 % Student-t interval of the mean (None for fewer than two values)."""
        s = self.std()
        if s is None:
            return None, None
        from scipy.stats import t as student

        h = float(student.ppf(0.975, self.n - 1)) * s / math.sqrt(self.n)
        m = self.mean()
        return m - h, m + h


def wilson(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """95 % Wilson score interval of a binomial proportion k / n."""
    if n == 0:
        return 0.0, 1.0
    p = k / n
    den = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    lo = 0.0 if k == 0 else max(0.0, centre - half)
    hi = 1.0 if k == n else min(1.0, centre + half)
    return lo, hi


def fmt(v) -> str:
    """One CSV field: empty for None, shortest repr for floats (float32 kept as float32)."""
    if v is None:
        return ""
    if isinstance(v, (bool, np.bool_)):
        return "1" if v else "0"
    if isinstance(v, np.floating):
        return str(v)
    if isinstance(v, float):
        r = repr(v)          # parameter values as given (0.0, 1.0075); statistics to 10 digits
        return r if len(r) <= 12 else format(v, ".10g")
    return str(v)


def _csv_text(header: Sequence[str], rows: Iterable[Sequence]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for r in rows:
        w.writerow([fmt(x) for x in r])
    return buf.getvalue()


class _AtomicCSV:
    """A CSV written row block by row block into a temp file, moved into place on close."""

    def __init__(self, path: Path, header: Sequence[str]):
        import tempfile

        from hapjax.runner import _umask

        self.path = path
        fd, self.tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
        os.chmod(self.tmp, 0o666 & ~_umask())
        self.f = os.fdopen(fd, "w", newline="")
        self.w = csv.writer(self.f, lineterminator="\n")
        self.w.writerow(header)

    def rows(self, rows) -> None:
        self.w.writerows(rows)

    def close(self) -> None:
        self.f.flush()
        os.fsync(self.f.fileno())
        self.f.close()
        os.replace(self.tmp, self.path)

    def abort(self) -> None:
        self.f.close()
        try:
            os.unlink(self.tmp)
        except FileNotFoundError:
            pass


def _f32(a) -> list[str]:
    return [str(x) for x in np.asarray(a, np.float32)]


def setting_segments(plan: Plan, s: int):
    """(chunk, lo, hi) slices of the chunks holding setting s's items, in item order."""
    g, pos = (int(x) for x in plan.where[s])
    grp = plan.groups[g]
    a, b = pos * plan.per_setting, (pos + 1) * plan.per_setting
    out = []
    for k in range(a // plan.chunk, (b - 1) // plan.chunk + 1):
        base = k * plan.chunk
        out.append((grp.first_chunk + k, max(a, base) - base, min(b, base + plan.chunk) - base))
    return out


class _ChunkCache:
    """Holds at most one loaded chunk (memory follows the chunk)."""

    def __init__(self, store):
        self.store, self.i, self.data = store, None, None

    def get(self, i):
        if i != self.i:
            self.data = None
            self.data = self.store.load(i)
            self.i = i
        return self.data


def value_columns(plan: Plan, s: int) -> list:
    st = plan.settings[s]
    return [st[n] for n in plan.axis_names]


def explore_header(plan: Plan) -> list[str]:
    h = ["setting", "scenario"] + plan.axis_names + ["trials"]
    for q in ("gamma_per_l", "gamma", "l"):
        h += [f"{q}_mean", f"{q}_std", f"{q}_lo", f"{q}_hi"]
    return h + ["covered_rate", "covered_lo", "covered_hi"]


def confusion_header(plan: Plan) -> list[str]:
    h = ["setting"] + plan.axis_names
    if "samples" not in plan.axis_names:
        h.append("samples")
    h += ["trials", "decisions", "rate", "rate_lo", "rate_hi"]
    for k in range(1, plan.n_samples + 1):
        h += [f"rate_{k}", f"rate_{k}_lo", f"rate_{k}_hi"]
    return h


def _explore_setting(plan: Plan, s: int, cache: _ChunkCache, tw) -> list:
    """Stream setting s (explore): its per-trial rows into `tw`, its results row back."""
    scen = plan.scenario_names[plan.settings[s]["scenario"]]
    acc = {q: Moments() for q in ("gamma_per_l", "gamma", "l")}
    n_cov, t0 = 0, 0
    for i, lo, hi in setting_segments(plan, s):
        seg = {k: v[lo:hi] for k, v in cache.get(i).items()}
        for q in acc:
            acc[q].add(seg[q])
        n_cov += int(np.sum(seg["covered"]))
        if tw:
            n = hi - lo
            tw.rows(zip([scen] * n, range(t0, t0 + n), seg["l"].tolist(), _f32(seg["gamma"]),
                        _f32(seg["gamma_per_l"]), seg["covered"].astype(np.int8).tolist()))
        t0 += hi - lo
    row = [s, scen] + value_columns(plan, s) + [plan.spec.trials]
    for q in ("gamma_per_l", "gamma", "l"):
        row += [acc[q].mean(), acc[q].std(), *acc[q].interval()]
    return row + [n_cov / plan.spec.trials, *wilson(n_cov, plan.spec.trials)]


def _confusion_setting(plan: Plan, s: int, cache: _ChunkCache, tw) -> list:
    """Stream setting s (confusion): per-trial decisions into `tw`, its results row back."""
    k_s, N = int(plan.values["samples"][s]), plan.spec.trials
    correct = np.zeros(plan.n_samples, np.int64)
    item = 0
    for i, lo, hi in setting_segments(plan, s):
        dec = cache.get(i)["decided"][lo:hi]
        idx = item + np.arange(hi - lo)
        m, t = idx // N, idx % N
        correct += np.sum(dec == m[:, None], axis=0)
        if tw:
            tw.rows(np.concatenate([m[:, None] + 1, t[:, None], dec[:, :k_s] + 1], axis=1).tolist())
        item += hi - lo
    n = plan.per_setting
    rate = [(float(c / n), *wilson(int(c), n)) for c in correct]
    row = [s] + value_columns(plan, s) + ([] if "samples" in plan.axis_names else [k_s])
    row += [N, n, *rate[k_s - 1]]
    for k in range(plan.n_samples):
        row += list(rate[k]) if k < k_s else [None, None, None]
    return row


def trial_header(plan: Plan, s: int) -> list[str]:
    if plan.spec.study == "explore":
        return list(EXPLORE_COLUMNS)
    k_s = int(plan.values["samples"][s])
    return ["material", "trial"] + [f"decided_{k}" for k in range(1, k_s + 1)]


def write_outputs(plan: Plan, store, out: Path) -> list[dict]:
    """Stream every setting's items from the chunk files into results.csv and trials/*.csv.

    At most one chunk is in memory at a time; statistics are accumulated in trial order, so
    the files do not depend on the chunking.

    Returns:
      the results rows as dicts (header -> value), for the plots.
    """
    from hapjax.runner import atomic_write_text

    cache = _ChunkCache(store)
    want_trials = "trials" in plan.spec.outputs
    if want_trials:
        (out / "trials").mkdir(exist_ok=True)
    explore_ = plan.spec.study == "explore"
    header = explore_header(plan) if explore_ else confusion_header(plan)
    one = _explore_setting if explore_ else _confusion_setting
    rows = []
    for s in range(plan.n_settings):
        tw = (_AtomicCSV(out / "trials" / f"setting_{s:04d}.csv", trial_header(plan, s))
              if want_trials else None)
        try:
            rows.append(one(plan, s, cache, tw))
        except BaseException:
            if tw:
                tw.abort()
            raise
        if tw:
            tw.close()
    atomic_write_text(out / "results.csv", _csv_text(header, rows))
    return [dict(zip(header, r)) for r in rows]


# ============================================================================ run

def prepare_sweep(spec: SweepSpec, out, chunk: int | None = DEFAULT_CHUNK, overwrite: bool = False,
                  n_devices: int | None = None):
    """Plan a sweep (`plan_sweep`) and check its output folder, writing nothing.

    Returns:
      (plan, store) ready for `execute`.
    """
    from hapjax.runner import ChunkStore, process_info

    plan = plan_sweep(spec, chunk, n_devices)
    pi, pc = process_info()
    store = ChunkStore(Path(out), plan.config, n_chunks=len(plan.chunks), chunk_size=plan.chunk,
                       process_index=pi, process_count=pc)
    store.check(overwrite)
    return plan, store


def execute(plan: Plan, store, overwrite: bool = False, quiet: bool = False,
            desc: str | None = None) -> Path:
    """Run the pending chunks, then write results, trials, plots and provenance."""
    from hapjax import runner

    t0 = time.time()
    store.prepare(overwrite)
    if store.pending():
        runner.run_chunks(store, Executor(plan), plan.chunk_size, progress=not quiet, desc=desc)
    store.sync()
    out = store.out
    if store.process_index == 0:
        rows = write_outputs(plan, store, out)
        if "plot" in plan.spec.outputs:
            from hapjax.plots.sweep import plot_sweep

            plot_sweep(plan, rows, out)
        runner.write_provenance(out, runner.provenance(
            store.hash, plan.spec.seed, time.time() - t0,
            {"chunk": plan.chunk, "chunk_shape": plan.pad, "chunks": len(plan.chunks),
             "groups": len(plan.groups)}))
    return out


def run_sweep(spec: SweepSpec, out, chunk: int | None = DEFAULT_CHUNK, quiet: bool = False,
              overwrite: bool = False, n_devices: int | None = None) -> Path:
    """Validate, run (or resume) and write one sweep into folder `out`, each chunk sharded over
    `n_devices` local devices (default: all; the files do not depend on it)."""
    plan, store = prepare_sweep(spec, out, chunk, overwrite, n_devices)
    return execute(plan, store, overwrite=overwrite, quiet=quiet)


def list_params() -> str:
    """The table printed by `hapjax sweep --list-params`."""
    rows = [("name", "default", "allowed", "studies", "kind", "meaning")]
    for n, p in PARAMS.items():
        d = p.default
        if "confusion" in p.studies and n in STUDY_DEFAULTS["confusion"]:
            d = f"{p.default} (confusion: {STUDY_DEFAULTS['confusion'][n]})"
        kind = "static" if not p.traced else "traced"
        rows.append((n, str(d), p.allowed(), ",".join(p.studies), kind, p.doc))
    w = [max(len(r[i]) for r in rows) for i in range(5)]
    lines = ["  ".join(r[i].ljust(w[i]) for i in range(5)) + "  " + r[5] for r in rows]
    return "\n".join(x.rstrip() for x in lines) + "\n"
