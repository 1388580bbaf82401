"""JAX configuration for the whole test suite, set once before jax is imported anywhere.

`HAPJAX_TEST_COMPILES=1 python -m pytest ...` also prints, at the end, the tests that spent the
most time tracing, lowering and compiling (JAX's own compile events), and how many XLA compiles
each ran: where the suite's time goes. `HAPJAX_TEST_COMPILES=FILE` also appends a line per test
to FILE as it finishes (wall, trace, lower, compile seconds, compiles, test), and to FILE.programs
a line per XLA program compiled or loaded (its name and seconds) and per persistent-cache miss.
"""
import atexit
import logging
import os
import shutil
import tempfile
import time
from collections import defaultdict

import pytest

# Two host devices so sharding tests can run on a CPU-only machine; float32 everywhere.
os.environ.setdefault("XLA_FLAGS", "--xla_force_host_platform_device_count=2")
os.environ.setdefault("JAX_PLATFORMS", "cpu")
# Under pytest-xdist each worker runs its XLA programs on one thread: the workers already share the
# cores, and two Eigen pools of all the cores each would fight over them
if os.environ.get("PYTEST_XDIST_WORKER") and "xla_cpu_multi_thread_eigen" not in os.environ["XLA_FLAGS"]:
    os.environ["XLA_FLAGS"] += " --xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"
# The session's caches, in one new empty folder removed at the end (hermetic): JAX's persistent
# compilation cache and hapjax's executable cache (`hapjax.engine.cache`, $HAPJAX_CACHE/executables;
# keyed by a digest of hapjax's sources, so an edited kernel never loads a stale program). Under
# pytest-xdist (`-n 2`) the workers inherit the controller's folder through the environment, and so
# do the command-line runs in subprocesses: a kernel one process compiled, another loads, without
# tracing it again. The process that made the folder removes it.
_XLA_CACHE = os.environ.get("HAPJAX_TEST_XLA_CACHE")
if not _XLA_CACHE:
    _XLA_CACHE = os.environ["HAPJAX_TEST_XLA_CACHE"] = tempfile.mkdtemp(prefix="hapjax-tests-xla-")
    atexit.register(shutil.rmtree, _XLA_CACHE, ignore_errors=True)
os.environ.setdefault("HAPJAX_CACHE", _XLA_CACHE)
os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", _XLA_CACHE)
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0")

import jax  # noqa: E402

jax.config.update("jax_enable_x64", False)

# Each test module's in-memory caches (JAX's, the executables hapjax keeps for the process) are
# cleared when it ends (`_fresh_jax_caches`), so that compiled kernels do not pile up in memory over
# the whole suite; a later module that needs the same kernel loads it from the session's folder.
def _session_cache():
    jax.config.update("jax_compilation_cache_dir", _XLA_CACHE)
    # every program, however small (the small ones — keys, folds, one-op helpers — are compiled
    # again in every module and in both workers: 1,981 XLA compiles in a profiled run); the
    # command line's runs in this process set 0.5 s, as they do for a user
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0)


_session_cache()


@pytest.fixture(scope="module", autouse=True)
def _fresh_jax_caches():
    _session_cache()
    yield
    jax.clear_caches()
    from hapjax.engine import cache

    cache.clear_memory()

#: The test files that take longest (worker seconds, `HAPJAX_TEST_COMPILES`), run first: under
#: `--dist loadfile` each file goes whole to the next free worker (pyproject's `addopts` keep the
#: collection's order), so the last files to start are short ones and the workers finish
#: together. A file not named here runs after these, in the usual order.
HEAVY_FIRST = ("test_readings.py", "test_window.py", "test_explore.py", "test_sweep.py", "test_fit.py",
               "test_reproduce.py", "test_policies.py", "test_target.py", "test_edges.py", "test_study.py",
               "test_perception.py", "test_pool.py")


def pytest_collection_modifyitems(config, items):
    rank = {name: i for i, name in enumerate(HEAVY_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))     # stable: a file keeps its order


_EVENTS = {"/jax/core/compile/jaxpr_trace_duration": "trace",
           "/jax/core/compile/jaxpr_to_mlir_module_duration": "lower",
           "/jax/core/compile/backend_compile_duration": "compile"}
_COMPILES = defaultdict(lambda: defaultdict(float))
_CURRENT = ["(collection)"]


def _listener(event, duration, **_):
    what = _EVENTS.get(event)
    if what:
        c = _COMPILES[_CURRENT[0]]
        c[what] += duration
        if what == "compile":
            c["n"] += 1


class _ProgramLog(logging.Handler):
    """Each XLA program's compile (or persistent-cache load) with its name and seconds, and the
    cache's misses, under the test that ran them: FILE.programs, one line each."""

    def __init__(self, path):
        super().__init__(logging.DEBUG)
        self.path = path

    def emit(self, record):
        msg = record.getMessage()
        if msg.startswith(("Finished XLA compilation", "PERSISTENT COMPILATION CACHE MISS")):
            with open(self.path, "a") as f:
                f.write(f"{_CURRENT[0]}\t{msg[:160]}\n")


if os.environ.get("HAPJAX_TEST_COMPILES"):
    jax.monitoring.register_event_duration_secs_listener(_listener)
    if os.environ["HAPJAX_TEST_COMPILES"] not in ("1", "yes", "true"):
        for name in ("jax._src.dispatch", "jax._src.compiler"):
            lg = logging.getLogger(name)
            lg.setLevel(logging.DEBUG)
            lg.addHandler(_ProgramLog(os.environ["HAPJAX_TEST_COMPILES"] + ".programs"))

    @pytest.hookimpl(hookwrapper=True)
    def pytest_runtest_protocol(item, nextitem):
        _CURRENT[0] = item.nodeid
        t0 = time.perf_counter()
        yield
        c = _COMPILES[item.nodeid]
        c["wall"] += time.perf_counter() - t0
        log = os.environ.get("HAPJAX_TEST_COMPILES")
        if log not in ("1", "yes", "true"):          # a file name: one line per test, as they finish
            with open(log, "a") as f:
                f.write(f"{c['wall']:.2f}\t{c['trace']:.2f}\t{c['lower']:.2f}\t{c['compile']:.2f}\t"
                        f"{int(c['n'])}\t{item.nodeid}\n")

    def pytest_terminal_summary(terminalreporter):
        tr = terminalreporter
        rows = sorted(_COMPILES.items(), key=lambda kv: -(kv[1]["trace"] + kv[1]["lower"] + kv[1]["compile"]))
        tot = {k: sum(c[k] for c in _COMPILES.values()) for k in ("wall", "trace", "lower", "compile", "n")}
        tr.write_sep("=", "JAX trace / lower / compile per test (HAPJAX_TEST_COMPILES)")
        tr.write_line(f"all: wall {tot['wall']:.1f} s, trace {tot['trace']:.1f} s, lower {tot['lower']:.1f} s, "
                      f"XLA compile {tot['compile']:.1f} s in {int(tot['n'])} compiles")
        for nodeid, c in rows[:40]:
            tr.write_line(f"{c['wall']:7.1f} s wall {c['trace']:6.1f} trace {c['lower']:6.1f} lower "
                          f"{c['compile']:6.1f} compile {int(c['n']):4d} n  {nodeid}")
