"""Compiled trial kernels kept on disk: a warm run loads an executable instead of tracing one.

`run_batch` here takes the arguments of `hapjax.engine.kernels.run_batch` and returns what it
returns, bit for bit. The first call with a given key traces and compiles the kernel
(`jit(...).lower(...).compile()`, exactly what the jitted call does), keeps the executable in
memory for this process, and writes it serialized (`jax.experimental.serialize_executable`) to
the cache folder; a later process with the same key reads it back and runs it, skipping the
Python tracing, the lowering and the XLA compile.

The key covers everything static: the hapjax version and a digest of its source files, the jax
and jaxlib versions, the backend, its platform version and the devices the executable runs on,
`XLA_FLAGS` and the jax options that change a program (x64, the PRNG), the kernel, the
`ExploreConfig` (reading, policy, tie rule, horizon), trace, slots, the mesh, and the pytree
structure, shape, dtype and sharding of every argument. Only readings and policies that ship
with hapjax are kept on disk (a user's reading may change under the same name); the others, a
run over several JAX processes, or a key that misses, take the ordinary path: traced, compiled
(then stored, when allowed). A file that cannot be read or loaded is ignored and rewritten.

Folder: `$HAPJAX_CACHE/executables` (default `$XDG_CACHE_HOME/hapjax/executables`, i.e.
`~/.cache/hapjax/executables`); `HAPJAX_CACHE=off` turns this cache off (the test suite keeps one
folder for its session: tests/conftest.py).
Loading a file runs code from it (pickle): the folder is the user's own, like JAX's cache.
"""

from __future__ import annotations

import hashlib
import json
import os
import pickle
import sys
import tempfile
from contextlib import contextmanager
from functools import lru_cache
from pathlib import Path

from hapjax.engine.devices import shard_batch

#: Bump when the file layout changes: older files then miss and are rewritten.
FORMAT = "hapjax-executable/1"
OFF = ("off", "0", "none", "false", "no")

_MEMORY: dict[str, object] = {}      # key -> jax.stages.Compiled, for this process
#: What the last `run_batch` did: 'memory', 'disk', 'compiled' (then stored) or 'jit' (not kept).
#: Read by the tests and by `hapjax bench`.
stats = {"memory": 0, "disk": 0, "compiled": 0, "jit": 0, "last": None}


_OFF = [0]                           # > 0 inside `off()`


@contextmanager
def off():
    """Within this block the cache is neither read nor written (`hapjax bench` times cold compiles)."""
    _OFF[0] += 1
    try:
        yield
    finally:
        _OFF[0] -= 1


def clear_memory() -> None:
    """Forget the executables this process keeps in memory (the files stay): a later run loads
    its kernel from disk again. What `jax.clear_caches()` is to JAX's own caches."""
    _MEMORY.clear()


def cache_root() -> Path | None:
    """$HAPJAX_CACHE, else $XDG_CACHE_HOME/hapjax (~/.cache/hapjax); None when HAPJAX_CACHE=off."""
    if _OFF[0]:
        return None
    where = os.environ.get("HAPJAX_CACHE")
    if where and where.strip().lower() in OFF:
        return None
    if where:
        return Path(where)
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "hapjax"


def folder() -> Path | None:
    """Where executables are kept, created on demand; None when off or not writable.

    On unless HAPJAX_CACHE or HAPJAX_EXECUTABLES says off (HAPJAX_EXECUTABLES=0 keeps JAX's own
    persistent compilation cache, `hapjax.engine.xla_cache`, and traces every run)."""
    if os.environ.get("HAPJAX_EXECUTABLES", "").strip().lower() in OFF:
        return None
    root = cache_root()
    if root is None:
        return None
    path = root / "executables"
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError:
        return None
    return path if os.access(path, os.W_OK | os.X_OK) else None


@lru_cache(maxsize=1)
def source_digest() -> str:
    """sha256 of hapjax's Python sources (paths and bytes): an edited kernel never loads a stale
    executable, even under the same version number."""
    base = Path(__file__).resolve().parents[1]
    h = hashlib.sha256()
    for p in sorted(base.rglob("*.py")):
        h.update(str(p.relative_to(base)).encode())
        h.update(b"\0")
        h.update(p.read_bytes())
        h.update(b"\0")
    return h.hexdigest()


def _shipped(config) -> bool:
    """The reading and policy are hapjax's own (a user's may change under the same name)."""
    from hapjax.model.policies import get_policy
    from hapjax.model.readings import get_reading

    try:
        fns = (get_reading(config.reading), get_policy(config.policy))
    except Exception:
        return False
    return all(getattr(f, "__module__", "").startswith("hapjax.") for f in fns)


def _sharding_text(x) -> str:
    s = getattr(x, "sharding", None)
    if s is None:
        return "host"
    ids = sorted(d.id for d in s.device_set)
    spec = getattr(s, "spec", None)
    return f"{type(s).__name__}:{ids}:{spec}"


def key_of(args: tuple, static: dict, function: str = "hapjax.engine.kernels.run_batch") -> dict:
    """The document the key hashes: everything that changes the compiled program."""
    import jax
    import jaxlib

    import hapjax

    leaves, tree = jax.tree_util.tree_flatten(args)
    backend = jax.devices()[0].client
    mesh = static.get("mesh")
    static_doc = {k: (repr(v) if k != "mesh" else None) for k, v in sorted(static.items())}
    cfg = static.get("config")
    if cfg is not None:
        static_doc["config"] = [cfg.reading, cfg.tie, cfg.horizon, cfg.policy]
    if mesh is not None:
        static_doc["mesh"] = [list(mesh.axis_names), list(mesh.devices.shape),
                              [d.id for d in mesh.devices.flat]]
    opts = {k: str(jax.config.values.get(k)) for k in (
        "jax_enable_x64", "jax_default_prng_impl", "jax_threefry_partitionable",
        "jax_default_matmul_precision", "jax_numpy_dtype_promotion")}
    return {
        "format": FORMAT, "hapjax": hapjax.__version__, "source": source_digest(),
        "jax": jax.__version__, "jaxlib": jaxlib.__version__, "python": sys.version.split()[0],
        "backend": jax.default_backend(), "platform_version": str(backend.platform_version),
        "devices": [f"{d.id}:{d.device_kind}" for d in jax.devices()],
        "xla_flags": os.environ.get("XLA_FLAGS", ""), "options": opts,
        "function": function, "static": static_doc,
        "tree": str(tree),
        "leaves": [[list(getattr(x, "shape", ())), str(getattr(x, "dtype", type(x).__name__)),
                    _sharding_text(x)] for x in leaves],
    }


def _digest(doc: dict) -> str:
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()


def _write(path: Path, data: bytes) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _devices_of(compiled) -> list:
    """The devices the executable runs on, in the order it was compiled for."""
    return list(compiled.runtime_executable().local_devices())


def _load(path: Path, doc: dict):
    """The executable stored at `path` for `doc`, or None (absent, unreadable, another key)."""
    import jax
    from jax.experimental import serialize_executable as se

    try:
        blob = path.read_bytes()
    except OSError:
        return None
    try:
        entry = pickle.loads(blob)
        if entry.get("format") != FORMAT or entry.get("key") != doc:
            return None
        by_id = {d.id: d for d in jax.devices()}
        devices = [by_id[i] for i in entry["device_ids"]]
        return se.deserialize_and_load(entry["executable"], entry["in_tree"], entry["out_tree"],
                                       execution_devices=devices)
    except Exception:   # a truncated or foreign file, a jaxlib that cannot load it: compile
        return None


def _store(path: Path, doc: dict, compiled) -> None:
    from jax.experimental import serialize_executable as se

    try:
        exe, in_tree, out_tree = se.serialize(compiled)
        blob = pickle.dumps({"format": FORMAT, "key": doc, "executable": exe, "in_tree": in_tree,
                             "out_tree": out_tree,
                             "device_ids": [d.id for d in _devices_of(compiled)]})
        _write(path, blob)
    except Exception:   # a full disk, an executable that cannot be serialized: run on, uncached
        pass


def _compile_fresh(lowered):
    """`lowered.compile()` by XLA in this process, never read from JAX's persistent compilation
    cache. An executable that JAX loaded from its cache and that is serialized again loses kernels:
    on jax/jaxlib 0.10.2 XLA:CPU a third process that loads it fails at its first device-to-host
    copy ("NOT_FOUND: Function broadcast_add_fusion.1 not found", or another fusion's name).
    Compiled afresh, it loads in any process (tests/test_cache.py replays the three processes).
    JAX's cache is left as it was: on, at the same folder."""
    import jax
    from jax.experimental.compilation_cache import compilation_cache as jax_cache

    was = jax.config.jax_enable_compilation_cache
    jax_cache.reset_cache()          # JAX decides once per process whether its cache is used
    jax.config.update("jax_enable_compilation_cache", False)
    try:
        return lowered.compile()
    finally:
        jax.config.update("jax_enable_compilation_cache", was)
        jax_cache.reset_cache()


def _compiled(function: str, jitted, args: tuple, static: dict, lower_args: tuple):
    """`jitted` compiled for `args` (its dynamic arguments) and `static`: from this process's
    memory, from disk, or lowered with `lower_args` and compiled now (then stored)."""
    where = folder()
    if where is None:
        return None
    import jax

    if jax.process_count() > 1:
        return None
    doc = key_of(args, static, function)
    key = _digest(doc)
    hit = _MEMORY.get(key)
    if hit is not None:
        stats["memory"] += 1
        stats["last"] = "memory"
        return hit
    path = where / f"{key}.exe"
    compiled = _load(path, doc)
    if compiled is not None:
        stats["disk"] += 1
        stats["last"] = "disk"
    else:
        compiled = _compile_fresh(jitted.lower(*lower_args))
        _store(path, doc, compiled)
        stats["compiled"] += 1
        stats["last"] = "compiled"
    _MEMORY[key] = compiled
    return compiled


def compiled_batch(table, scenario, params, keys, *, config=None, trace: bool = False,
                   kernel: str = "fast", mesh=None, slots=None):
    """The compiled `kernels.run_batch` for these arguments, from memory, disk, or compiled now;
    None when it is not to be kept (cache off, a user's reading or policy, several processes)."""
    from hapjax.engine.kernels import run_batch as jitted
    from hapjax.model.config import ExploreConfig

    config = ExploreConfig() if config is None else config
    if folder() is None or not _shipped(config):
        return None
    args = (table, scenario, params, keys)
    return _compiled("hapjax.engine.kernels.run_batch", jitted, args,
                     dict(config=config, trace=trace, kernel=kernel, mesh=mesh, slots=slots),
                     args + (config, trace, kernel, mesh, slots))


def run_batch(table, scenario, params, keys, config=None, trace: bool = False, kernel: str = "fast",
              mesh=None, slots=None):
    """`hapjax.engine.kernels.run_batch`, through the executable cache when it may be used."""
    from hapjax.engine.kernels import run_batch as jitted
    from hapjax.model.config import ExploreConfig

    config = ExploreConfig() if config is None else config
    compiled = compiled_batch(table, scenario, params, keys, config=config, trace=trace, kernel=kernel,
                              mesh=mesh, slots=slots)
    if compiled is None:
        stats["jit"] += 1
        stats["last"] = "jit"
        return jitted(table, scenario, params, keys, config, trace, kernel, mesh, slots)
    return compiled(table, scenario, params, keys)


@lru_cache(maxsize=None)
def _jitted(name: str, mesh=None):
    """The small helpers a run calls before its kernel, jitted (their bits are those of the eager
    call: integer folds, a broadcast), so that a warm run loads them instead of compiling some
    fifteen one-op programs. With a mesh, their outputs come split over it along the batch, as
    the kernel takes them (no resharding program to compile at each start)."""
    import jax

    from hapjax.engine import kernels

    out = {} if mesh is None else {"out_shardings": jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec("batch"))}
    if name == "trial_keys":
        return jax.jit(kernels.trial_keys, static_argnums=(0, 2), **out)
    if name == "broadcast_params":
        return jax.jit(kernels.broadcast_params, static_argnums=(1,), **out)
    raise KeyError(name)


def trial_keys(seed: int, trial_ids, setting: int = 0, mesh=None):
    """`hapjax.engine.kernels.trial_keys`, its executable kept like the kernel's; with `mesh`,
    split over it along the batch (`devices.shard_batch`)."""
    import numpy as np

    from hapjax.engine import kernels

    ids = np.asarray(trial_ids)
    if folder() is None or ids.size == 0 or ids.min() < 0 or ids.max() >= 2**32:
        return shard_batch(kernels.trial_keys(seed, trial_ids, setting), mesh)
    ids = ids.astype(np.uint32)
    seed, setting = int(seed), int(setting)
    c = _compiled("hapjax.engine.kernels.trial_keys", _jitted("trial_keys", mesh), (ids,),
                  dict(seed=seed, setting=setting, mesh=mesh), (seed, ids, setting))
    return shard_batch(kernels.trial_keys(seed, ids, setting), mesh) if c is None else c(ids)


def broadcast_params(params, n: int, mesh=None):
    """`hapjax.engine.kernels.broadcast_params`, its executable kept like the kernel's; with
    `mesh`, split over it along the batch."""
    from hapjax.engine import kernels

    if folder() is None:
        return shard_batch(kernels.broadcast_params(params, n), mesh)
    c = _compiled("hapjax.engine.kernels.broadcast_params", _jitted("broadcast_params", mesh), (params,),
                  dict(n=int(n), mesh=mesh), (params, int(n)))
    return shard_batch(kernels.broadcast_params(params, n), mesh) if c is None else c(params)
