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
# no persistent compilation cache in tests (the CLI enables one by default): hermetic runs
os.environ.setdefault("HAPJAX_CACHE", "off")

import jax  # noqa: E402

jax.config.update("jax_enable_x64", False)

# One persistent XLA compilation cache for this session only (a new empty folder, removed at
# the end: still hermetic). Each test module's in-memory JAX caches are cleared when it ends
# (`_fresh_jax_caches`), so that compiled kernels do not pile up in memory over the whole
# suite; a later module that needs the same program (same HLO) then loads it from this folder
# instead of compiling it again.
# Under pytest-xdist (`-n 2`) the workers inherit the controller's folder through the
# environment, so a kernel one worker compiled is loaded by the other; the process that made the
# folder removes it.
_XLA_CACHE = os.environ.get("HAPJAX_TEST_XLA_CACHE")
if not _XLA_CACHE:
    _XLA_CACHE = os.environ["HAPJAX_TEST_XLA_CACHE"] = tempfile.mkdtemp(prefix="hapjax-tests-xla-")
    atexit.register(shutil.rmtree, _XLA_CACHE, ignore_errors=True)
jax.config.update("jax_compilation_cache_dir", _XLA_CACHE)
# every program, however small (the small ones — keys, folds, one-op helpers — are compiled again in
# every module and in both workers: 1,981 XLA compiles in a profiled run)
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0)


@pytest.fixture(scope="module", autouse=True)
def _fresh_jax_caches():
    yield
    jax.clear_caches()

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
