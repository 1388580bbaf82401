"""Benchmark suite: throughput of every implementation side by side in one process.

Exploration (touches per second, Scenario II, `nearest`, the paper's stop rule by default):
- ``numpy``: the plain NumPy reference loop (`tests/reference.py`'s `numpy_trial`, one trial at a
  time, float64, its own RNG) — only from a repository checkout, where `tests/` exists;
- ``dense``: the dense JAX reference kernel (every map recomputed, O(V²) a touch for `nearest`);
- ``incremental``: the per-trial incremental kernel with a full-grid argmax (vmapped);
- ``fast``: the windowed kernel with a proved argmax (the engine's default);
- ``fast/Ndev``: the same under `shard_map` over all N devices, when more than one is visible
  (e.g. ``XLA_FLAGS=--xla_force_host_platform_device_count=2`` on a 2-core CPU);
- ``explore/NAME``: reading NAME through `simulate` as `hapjax explore` runs it (the window
  kernel for the cell-wise readings it runs, `readings.CELLS`, else the generic kernel: that
  kernel's default chunk, every device, the trace kept).
Perception (classified samples per second, 5 samples a trial, λ = 0.5): a plain vectorised NumPy
classifier, `classify.classify_batch` on pre-built keys, and the whole study driver
`confusion.confusion_counts` (keys, classify, count on device), at each chunk size.

Every configuration is compiled first (compile time measured apart, with `jit(...).lower().compile()`;
for perception the first call, compile plus one run; cold compiles: JAX's persistent compilation
cache, which the `hapjax` command turns on, is off while `explore` and `perception` run),
then timed `repeats` times, the repeats interleaved across configurations so that a noisy
machine slows all of them alike; medians are reported, with ratios from the same run. Peak
memory is the process's resident high-water mark after each configuration (configurations run
in increasing batch size). Results are rows of dicts; `write` appends them to CSV files and
draws throughput against batch size.
"""

from __future__ import annotations

import csv
import dataclasses
import importlib.util
import os
import platform
import resource
import statistics
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

EXPLORE_KERNELS = ("fast", "incremental", "dense")


def _machine() -> dict:
    import jax

    return dict(jax=jax.__version__, backend=jax.default_backend(), devices=jax.device_count(),
                processor=platform.processor() or platform.machine(), cpus=os.cpu_count(),
                load_avg_1min=round(os.getloadavg()[0], 2), host=platform.node())


def _peak_rss_mb() -> float:
    """The process's resident high-water mark (MB): since the last `_reset_peak_rss`, where Linux
    can reset it (/proc/self/clear_refs), else since the process started."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024.0
    except (OSError, ValueError, IndexError):
        pass
    kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return kb / 1024.0 if sys.platform != "darwin" else kb / 2**20


def _reset_peak_rss() -> None:
    """Start a new high-water mark at the current resident size (Linux), so that each row's peak
    is its own, not the running maximum of the rows before it."""
    try:
        Path("/proc/self/clear_refs").write_text("5")
    except OSError:
        pass


def _peak_of(fn, *args, **kwargs):
    """(fn(*args, **kwargs), the peak resident MB while it ran)."""
    _reset_peak_rss()
    out = fn(*args, **kwargs)
    return out, _peak_rss_mb()


def _load_reference(root: Path | None):
    """tests/reference.py of a repository checkout, or None."""
    for base in ([root] if root else []) + [Path.cwd(), Path(__file__).resolve().parents[2]]:
        f = Path(base) / "tests" / "reference.py"
        if f.exists():
            spec = importlib.util.spec_from_file_location("hapjax_bench_reference", f)
            mod = importlib.util.module_from_spec(spec)
            spec.loader.exec_module(mod)
            return mod
    return None


def _interleaved(fns: dict, repeats: int, progress=None, peaks: dict | None = None) -> dict:
    """Time each callable `repeats` times, round-robin; returns {name: [seconds]}. With `peaks`,
    each name's peak resident MB over its own calls is raised into peaks[name]."""
    times = {k: [] for k in fns}
    for r in range(repeats):
        for k, fn in fns.items():
            _reset_peak_rss()
            t0 = time.perf_counter()
            fn()
            times[k].append(time.perf_counter() - t0)
            if peaks is not None:
                peaks[k] = max(peaks.get(k, 0.0), _peak_rss_mb())
            if progress:
                progress(f"repeat {r + 1}/{repeats} {k}: {times[k][-1]:.3f} s")
    return times


def _cold(fn):
    """Run `fn` with JAX's persistent compilation cache off (restored after), so its compile times
    are cold compiles: the `hapjax` command turns the cache on, and a kernel unchanged since an
    earlier run would otherwise be loaded from disk in a fraction of its compile time."""
    import functools

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        import jax

        from hapjax.engine import cache

        was = jax.config.jax_enable_compilation_cache
        jax.config.update("jax_enable_compilation_cache", False)
        try:
            with cache.off():          # nor hapjax's own executables
                return fn(*args, **kwargs)
        finally:
            jax.config.update("jax_enable_compilation_cache", was)
    return wrapper


@_cold
def explore(scenario: str = "II", fill: str = "nearest", trials: int = 4096,
            batches=(64, 256, 1024), kernels=("fast", "incremental"), dense_trials: int = 8,
            numpy_trials: int = 3, repeats: int = 3, max_touches: int = 100, seed: int = 0,
            progress=None, root: Path | None = None, readings=(), reading_trials: int = 4096,
            policies=()) -> list[dict]:
    """Touches per second of each kernel and batch size (plus the dense and NumPy baselines).

    Args:
      trials: trials per timed run of the fast/incremental kernels (split into batches of the
        configuration's size; every batch the same compiled shape).
      batches: batch (chunk) sizes to measure.
      kernels: which of 'fast', 'incremental' to measure at every batch size.
      dense_trials: trials (one batch) of the dense kernel; 0 to skip.
      numpy_trials: trials of the NumPy loop; 0 to skip (skipped outside a repository checkout).
      readings: other readings (names or FILE.py:NAME), one row each (kernel `explore/NAME`):
        `reading_trials` trials through `simulate` as `hapjax explore` runs them (the generic
        kernel, its default chunk, every device, the trace kept); its compile time is the first
        call's time beyond the median of the timed ones.
      policies: policies other than π_tar, one row each (`explore/NAME`) as for `readings`,
        under the reading `fill`.

    Returns:
      One row per configuration: kernel, batch, trials, touches, median_s, touches_per_s,
      compile_s, peak_rss_mb, the ratios to the NumPy and dense baselines, and the machine.
    """
    from hapjax.engine import kernels as ex
    from hapjax.model.config import ExploreConfig
    from hapjax.model.materials import default_table
    from hapjax.model.params import ExploreParams
    from hapjax.model.readings import resolve_reading
    from hapjax.model.scenarios import load_scenario
    from hapjax.studies.simulate import default_chunk, simulate

    table = default_table()
    sc = dataclasses.replace(load_scenario(scenario, table), name="")
    cfg = ExploreConfig(fill=fill, horizon=max_touches)
    params = ExploreParams(max_touches=max_touches)
    import jax

    n_dev = jax.local_device_count()
    configs = [(k, b) for b in sorted(batches) for k in kernels]
    if n_dev > 1 and "fast" in kernels:   # the fast kernel under shard_map over every device
        configs += [(f"fast/{n_dev}dev", b) for b in sorted(batches) if b % n_dev == 0]
    cfgs = {}
    for r in readings:
        cfgs["explore/" + r.rpartition(":")[2]] = ExploreConfig(resolve_reading(r), horizon=max_touches)
    for pol in policies:
        cfgs["explore/" + pol] = ExploreConfig(fill, horizon=max_touches, policy=pol)
    configs += [(k, min(default_chunk(c), reading_trials)) for k, c in cfgs.items()]
    if dense_trials:
        configs.append(("dense", dense_trials))
    mesh = None
    if n_dev > 1:
        from hapjax.engine.devices import batch_mesh, replicate, shard_batch

        mesh = batch_mesh()
        tab_r, sc_r = replicate((table, sc), mesh)
    calls, touches, compile_s, rss = {}, {}, {}, {}
    for k, b in configs:
        _reset_peak_rss()                 # each row's peak: its compile, warm-up and timed runs
        if k in cfgs:                     # through simulate, as `hapjax explore` runs it
            def run(c=cfgs[k]):
                return int(np.sum(simulate(sc, reading_trials, table=table, params=params, reading=c.reading,
                                           policy=c.policy, trace=True).l))
            t0 = time.perf_counter()
            touches[(k, b)] = run()
            first = time.perf_counter() - t0
            t0 = time.perf_counter()
            run()
            compile_s[(k, b)] = max(first - (time.perf_counter() - t0), 0.0)
            calls[(k, b)] = run
            rss[(k, b)] = _peak_rss_mb()
            if progress:
                progress(f"compiled {k} in about {compile_s[(k, b)]:.1f} s")
            continue
        n = dense_trials if k == "dense" else reading_trials if k in cfgs else trials
        nb = -(-n // b)
        keys = [ex.trial_keys(seed, np.arange(i * b, (i + 1) * b)) for i in range(nb)]
        p = ex.broadcast_params(params, b)
        tab, scn, m_k, kern = table, sc, None, k
        if "/" in k:
            keys, p, tab, scn, m_k, kern = shard_batch(keys, mesh), shard_batch(p, mesh), tab_r, sc_r, mesh, "fast"
        t0 = time.perf_counter()
        compiled = ex.run_batch.lower(tab, scn, p, keys[0], cfg, False, kern, m_k).compile()
        compile_s[(k, b)] = time.perf_counter() - t0

        def run(compiled=compiled, keys=keys, p=p, tab=tab, scn=scn):
            return sum(int(np.sum(np.asarray(compiled(tab, scn, p, kk).l))) for kk in keys)

        touches[(k, b)] = run()            # warm up; touches are the same every run
        calls[(k, b)] = run
        rss[(k, b)] = _peak_rss_mb()
        if progress:
            progress(f"compiled {k} batch {b} in {compile_s[(k, b)]:.1f} s")
    fns = dict(calls)
    ref = _load_reference(root) if numpy_trials else None
    if ref is not None:
        m, task, start = np.asarray(sc.materials), tuple(int(t) for t in sc.task), np.asarray(sc.start)
        arrays = table.as_numpy()
        np_touch = {}

        def numpy_run():
            rng = np.random.default_rng(seed)
            np_touch["n"] = sum(ref.numpy_trial(arrays, m, start, task, params, fill, rng)["l"]
                                for _ in range(numpy_trials))
        fns[("numpy", 1)] = numpy_run
    times = _interleaved(fns, repeats, progress, peaks=rss)
    med = {kb: statistics.median(t) for kb, t in times.items()}
    rate = {kb: touches[kb] / med[kb] for kb in calls}
    if ref is not None:
        rate[("numpy", 1)] = np_touch["n"] / med[("numpy", 1)]
        touches[("numpy", 1)] = np_touch["n"]
    base_np = rate.get(("numpy", 1))
    base_dense = rate.get(("dense", dense_trials)) if dense_trials else None
    mach = _machine()
    stamp = datetime.now(timezone.utc).isoformat(timespec="seconds")
    rows = []
    for kb in list(calls) + ([("numpy", 1)] if ref is not None else []):
        k, b = kb
        rows.append(dict(timestamp=stamp, study="explore", scenario=scenario, fill=fill, kernel=k, batch=b,
                         trials=(numpy_trials if k == "numpy" else dense_trials if k == "dense"
                                 else reading_trials if k in cfgs else trials),
                         work=touches[kb], repeats=repeats, median_s=round(med[kb], 5),
                         all_s=" ".join(f"{t:.4f}" for t in times[kb]), per_s=round(rate[kb], 1),
                         compile_s=round(compile_s.get(kb, 0.0), 2), peak_rss_mb=round(rss.get(kb, _peak_rss_mb()), 1),
                         # the baselines run `fill`: an `explore/NAME` row runs another model
                         over_numpy=round(rate[kb] / base_np, 2) if base_np and k not in cfgs else "",
                         over_dense=round(rate[kb] / base_dense, 2) if base_dense and k not in cfgs else "",
                         **mach))
    return rows


def _numpy_classify(mu_E, sig_E, mu_C, sig_C, m, n_samples, noise, rng):
    """Plain NumPy MAP classification of trials of true material m (the perception baseline)."""
    sE = np.hypot(sig_E[m], noise * mu_E[m])[:, None]
    sC = np.hypot(sig_C[m], noise * mu_C[m])[:, None]
    e = mu_E[m][:, None] + sE * rng.standard_normal((len(m), n_samples))
    c = mu_C[m][:, None] + sC * rng.standard_normal((len(m), n_samples))
    ll = (-0.5 * ((e[..., None] - mu_E) / sig_E) ** 2 - np.log(sig_E)
          - 0.5 * ((c[..., None] - mu_C) / sig_C) ** 2 - np.log(sig_C)).sum(axis=1)
    return np.argmax(ll, axis=-1)


@_cold
def perception(trials: int = 1_000_000, samples: int = 5, chunks=(16384, 65536, 262144),
               numpy_trials: int = 100_000, repeats: int = 3, progress=None) -> list[dict]:
    """Classified samples per second: NumPy baseline and `classify_batch` at each chunk size."""
    import jax
    import jax.numpy as jnp

    from hapjax.engine import classify
    from hapjax.model.materials import default_table
    from hapjax.studies import confusion

    table = default_table()
    n = table.n
    fns, work, compile_s, rss = {}, {}, {}, {}
    base = jax.random.key(0)
    for chunk in sorted(chunks):
        _reset_peak_rss()
        nb = -(-trials // chunk)
        parts = []
        for i in range(nb):
            idx = jnp.arange(i * chunk, (i + 1) * chunk, dtype=jnp.uint32)
            keys = jax.vmap(lambda t: jax.random.fold_in(base, t))(idx)
            parts.append(((idx % n).astype(jnp.int32), jnp.full((chunk,), 0.5, jnp.float32), keys))
        jax.block_until_ready(parts)
        t0 = time.perf_counter()
        np.asarray(classify.classify_batch(table, *parts[0], samples))
        compile_s[("classify_batch", chunk)] = time.perf_counter() - t0

        def run(parts=parts):
            for mm, z, k in parts:
                np.asarray(classify.classify_batch(table, mm, z, k, samples))
        run()
        fns[("classify_batch", chunk)] = run
        work[("classify_batch", chunk)] = nb * chunk * samples
        rss[("classify_batch", chunk)] = _peak_rss_mb()
        per = max(1, trials // n)
        _reset_peak_rss()

        def counts(chunk=chunk, per=per):
            confusion.confusion_counts(table, per, samples=(1, samples), noises=(0.5,), seed=0, chunk=chunk)
        t0 = time.perf_counter()
        counts()
        compile_s[("confusion_counts", chunk)] = time.perf_counter() - t0
        fns[("confusion_counts", chunk)] = counts
        work[("confusion_counts", chunk)] = per * n * samples
        rss[("confusion_counts", chunk)] = _peak_rss_mb()
    t = table.as_numpy()
    arr = [np.asarray(t[k], np.float64) for k in ("mu_E", "sigma_E", "mu_C", "sigma_C")]
    m = np.arange(numpy_trials) % n
    fns[("numpy", numpy_trials)] = lambda: _numpy_classify(*arr, m, samples, 0.5, np.random.default_rng(0))
    work[("numpy", numpy_trials)] = numpy_trials * samples
    times = _interleaved(fns, repeats, progress, peaks=rss)
    med = {kb: statistics.median(v) for kb, v in times.items()}
    rate = {kb: work[kb] / med[kb] for kb in fns}
    base_np = rate[("numpy", numpy_trials)]
    mach = _machine()
    stamp = datetime.now(timezone.utc).isoformat(timespec="seconds")
    return [dict(timestamp=stamp, study="perception", scenario="", fill="", kernel=k, batch=b,
                 trials=work[(k, b)] // samples, work=work[(k, b)],
                 repeats=repeats, median_s=round(med[(k, b)], 5),
                 all_s=" ".join(f"{x:.4f}" for x in times[(k, b)]), per_s=round(rate[(k, b)], 1),
                 compile_s=round(compile_s.get((k, b), 0.0), 2),
                 peak_rss_mb=round(rss.get((k, b), _peak_rss_mb()), 1),
                 over_numpy=round(rate[(k, b)] / base_np, 2), over_dense="", **mach)
            for k, b in fns]


# ============================================================================ time to first result

#: What a user waits for, each in a fresh Python process: the CLI and the API, 8 trials.
START_COMMANDS = {
    "cli": ["-m", "hapjax.io.cli", "explore", "--scenario", "{scenario}", "--trials", "{trials}",
            "--quiet", "--out", "{out}"],
    "api": ["-c", "import hapjax; hapjax.simulate({scenario!r}, trials={trials})"],
}


def _child(argv: list[str], env: dict) -> tuple[float, float, int]:
    """(wall s, peak resident MB, exit code) of one fresh Python process."""
    import subprocess

    t0 = time.perf_counter()
    proc = subprocess.Popen([sys.executable, *argv], env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    proc.returncode = os.waitstatus_to_exitcode(status)
    kb = usage.ru_maxrss
    return wall, (kb / 1024.0 if sys.platform != "darwin" else kb / 2**20), proc.returncode


def start(scenario: str = "II", trials: int = 8, repeats: int = 3, progress=None) -> list[dict]:
    """Seconds to the first result in a fresh process: `hapjax explore` (cli) and
    `hapjax.simulate` (api), cold (an empty cache folder: everything traced and compiled) and
    warm (the folder a first run filled: hapjax's executables and JAX's compilation cache).

    Each repeat runs cold, then warm, for the CLI and the API in turn (interleaved, as the other
    rows), each time in a new `HAPJAX_CACHE` folder; the peak memory is the child's own.
    """
    import shutil
    import tempfile

    env0 = {k: v for k, v in os.environ.items() if k not in ("HAPJAX_CACHE", "JAX_COMPILATION_CACHE_DIR")}
    root = Path(__file__).resolve().parents[2]
    env0["PYTHONPATH"] = os.pathsep.join([str(root)] + [p for p in [env0.get("PYTHONPATH")] if p])
    times = {(w, t): [] for w in START_COMMANDS for t in ("cold", "warm")}
    peaks: dict = {}
    for r in range(repeats):
        for what, argv in START_COMMANDS.items():
            tmp = Path(tempfile.mkdtemp(prefix="hapjax-bench-start-"))
            try:
                env = dict(env0, HAPJAX_CACHE=str(tmp / "cache"))
                for temp in ("cold", "warm"):
                    out = tmp / f"out-{temp}"
                    args = [a.format(scenario=scenario, trials=trials, out=out) for a in argv]
                    wall, peak, rc = _child(args, env)
                    if rc != 0:
                        from hapjax.errors import HapjaxError

                        raise HapjaxError(f"bench start: `python {' '.join(args)}` exited with {rc}")
                    times[(what, temp)].append(wall)
                    peaks[(what, temp)] = max(peaks.get((what, temp), 0.0), peak)
                    if progress:
                        progress(f"repeat {r + 1}/{repeats} {what} {temp}: {wall:.2f} s")
            finally:
                shutil.rmtree(tmp, ignore_errors=True)
    mach = _machine()
    stamp = datetime.now(timezone.utc).isoformat(timespec="seconds")
    rows = []
    for (what, temp), ts in times.items():
        med = statistics.median(ts)
        rows.append(dict(timestamp=stamp, study="start", scenario=scenario, fill="nearest",
                         kernel=f"{what} {temp}", batch=trials, trials=trials, work=1, repeats=repeats,
                         median_s=round(med, 5), all_s=" ".join(f"{t:.4f}" for t in ts),
                         per_s=round(1.0 / med, 4), compile_s="", peak_rss_mb=round(peaks[(what, temp)], 1),
                         over_numpy="", over_dense="", **mach))
    return rows


# ============================================================================ sweeps

def sweep(scenario: str = "II", settings: int = 200, trials: int = 100, repeats: int = 3,
          progress=None) -> list[dict]:
    """A sweep against `simulate` running the same trials, in one process, interleaved.

    The sweep: `settings` values of α (1.01 to 1.02, trials of nearly one length) × `trials`
    trials of one scenario through `run_sweep` (chunks, chunk files, results.csv, the trial
    files, the plot), in a new folder each time. Beside it: the same sweep with a tenth of the
    trials (the marginal rate: extra touches over extra seconds, which leaves out what a sweep
    pays once: its plan, its plot) and `simulate` of settings × trials trials at the default
    parameters, as `hapjax explore` runs them (the trace kept). Compiles are paid in a warm-up
    before the timed repeats.
    """
    import shutil
    import tempfile

    from hapjax.studies.simulate import simulate
    from hapjax.studies.sweep import make_spec, run_sweep

    small = max(1, trials // 10)
    specs = {n: make_spec("explore", n, [("alpha", f"1.01:1.02:{settings}")], scenarios=[scenario])
             for n in (trials, small)}
    tmp = Path(tempfile.mkdtemp(prefix="hapjax-bench-sweep-"))

    def run_one(n):
        out = tmp / f"s{n}"
        shutil.rmtree(out, ignore_errors=True)
        run_sweep(specs[n], out, quiet=True)
        import csv as csv_

        with (out / "results.csv").open() as f:
            return int(round(sum(float(r["l_mean"]) * int(r["trials"]) for r in csv_.DictReader(f))))

    def explore_run():
        return int(np.sum(simulate(scenario, settings * trials, trace=True).l))

    fns = {("sweep", trials): lambda: run_one(trials), ("sweep", small): lambda: run_one(small),
           ("explore", settings * trials): explore_run}
    work, peaks, compile_s = {}, {}, {}
    try:
        for k, fn in fns.items():
            _reset_peak_rss()
            t0 = time.perf_counter()
            work[k] = fn()
            compile_s[k] = time.perf_counter() - t0
            peaks[k] = _peak_rss_mb()
            if progress:
                progress(f"warm-up {k[0]} {k[1]}: {compile_s[k]:.1f} s")
        times = _interleaved(fns, repeats, progress, peaks=peaks)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    med = {k: statistics.median(t) for k, t in times.items()}
    rate = {k: work[k] / med[k] for k in fns}
    big, lit = ("sweep", trials), ("sweep", small)
    marginal = (work[big] - work[lit]) / max(med[big] - med[lit], 1e-9)
    base = rate[("explore", settings * trials)]
    mach = _machine()
    stamp = datetime.now(timezone.utc).isoformat(timespec="seconds")

    def row(kernel, batch, trials_, work_, med_, all_s, per_s, peak):
        return dict(timestamp=stamp, study="sweep", scenario=scenario, fill="nearest", kernel=kernel,
                    batch=batch, trials=trials_, work=work_, repeats=repeats, median_s=round(med_, 5),
                    all_s=all_s, per_s=round(per_s, 1), compile_s="", peak_rss_mb=round(peak, 1),
                    over_numpy="", over_dense="", over_explore=round(per_s / base, 3), **mach)

    rows = [row(f"sweep {settings}x{n}", settings, settings * n, work[k], med[k],
                " ".join(f"{t:.4f}" for t in times[k]), rate[k], peaks[k])
            for n, k in ((trials, big), (small, lit))]
    rows.append(row(f"sweep marginal {small}->{trials}", settings, settings * (trials - small),
                    work[big] - work[lit], med[big] - med[lit], "", marginal, max(peaks[big], peaks[lit])))
    k = ("explore", settings * trials)
    rows.append(row("explore", 1, settings * trials, work[k], med[k], " ".join(f"{t:.4f}" for t in times[k]),
                    rate[k], peaks[k]))
    return rows


FIELDS = ["timestamp", "study", "scenario", "fill", "kernel", "batch", "trials", "work", "repeats",
          "median_s", "all_s", "per_s", "compile_s", "peak_rss_mb", "over_numpy", "over_dense",
          "jax", "backend", "devices", "processor", "cpus", "load_avg_1min", "host"]


def format_rows(rows: list[dict]) -> str:
    """A plain-text table of the rows (what the command prints)."""
    unit = {"explore": "touches/s", "perception": "samples/s", "sweep": "touches/s", "start": "runs/s"}
    out = [f"{'study':<10} {'kernel':<24} {'batch':>7} {'median s':>9} {'rate':>14} {'':<9} "
           f"{'compile s':>9} {'×numpy':>9} {'×dense':>8} {'peak MB':>8}"]
    for r in rows:
        comp = f"{r['compile_s']:>9.2f}" if r["compile_s"] != "" else f"{'':>9}"
        out.append(f"{r['study']:<10} {r['kernel']:<24} {r['batch']:>7} {r['median_s']:>9.3f} "
                   f"{r['per_s']:>14,.2f} {unit[r['study']]:<9} {comp} "
                   f"{str(r['over_numpy']):>9} {str(r.get('over_explore', r['over_dense'])):>8} "
                   f"{r['peak_rss_mb']:>8.0f}")
    return "\n".join(out)


def bench_markdown(rows: list[dict], command: str) -> str:
    """BENCH.md: this run's table (rate, compile, ratios) with the machine, jax, date and command."""
    m = rows[0]
    cpu = _cpu_model()
    lines = [
        "# hapjax bench", "",
        f"Written by `{command}` on {m['timestamp'][:10]} ({m['timestamp']}). Every row is a median of "
        f"{m['repeats']} interleaved repeats in this one run; compile is cold (`lower().compile()`, "
        "tracing included, persistent cache off). An `explore/NAME` row runs `simulate` as "
        "`hapjax explore` does (the kernel it lands on: the window kernel for the cell-wise readings "
        "it runs, else the generic kernel; that kernel's default chunk as batch, every device, the "
        "trace kept); its compile is the first call's time beyond the median.", "",
        f"Machine: {cpu}, {m['cpus']} CPUs, load average {m['load_avg_1min']} at the end; "
        f"jax {m['jax']} ({m['backend']}, {m['devices']} device{'s' if m['devices'] != 1 else ''}).", "",
    ]
    for study, unit in (("explore", "touches/s"), ("perception", "classified samples/s")):
        rs = [r for r in rows if r["study"] == study]
        if not rs:
            continue
        what = (f"Exploration, Scenario {rs[0]['scenario']}, `{rs[0]['fill']}`" if study == "explore"
                else "Perception, 5 samples a trial, λ = 0.5")
        lines += [f"## {what}", "", f"| kernel | batch | {unit} | compile s | × NumPy | × dense | peak MB |",
                  "|---|---:|---:|---:|---:|---:|---:|"]
        for r in rs:
            lines.append(f"| {r['kernel']} | {r['batch']} | {r['per_s']:,.0f} | {r['compile_s']:.2f} | "
                         f"{r['over_numpy'] or '—'} | {r['over_dense'] or '—'} | {r['peak_rss_mb']:.0f} |")
        lines.append("")
    rs = [r for r in rows if r["study"] == "start"]
    if rs:
        lines += [f"## Time to first result, Scenario {rs[0]['scenario']}, {rs[0]['trials']} trials, a fresh process",
                  "", "`cli`: `hapjax explore --scenario ... --trials ... --quiet --out ...`; `api`: "
                  "`python -c \"import hapjax; hapjax.simulate(...)\"`. Cold: an empty `HAPJAX_CACHE` "
                  "folder; warm: the folder the cold run filled. Peak: the process's own.", "",
                  "| what | median s | all s | peak MB |", "|---|---:|---|---:|"]
        lines += [f"| {r['kernel']} | {r['median_s']:.2f} | {r['all_s']} | {r['peak_rss_mb']:.0f} |" for r in rs]
        lines.append("")
    rs = [r for r in rows if r["study"] == "sweep"]
    if rs:
        lines += [f"## Sweep, Scenario {rs[0]['scenario']}, against `simulate` of the same trials", "",
                  "A sweep of `batch` settings (α) through `run_sweep` (chunk files, results, trial files, "
                  "plot); `marginal`: the extra touches of the larger sweep over its extra seconds; "
                  "`explore`: `simulate` of as many trials (trace kept), as `hapjax explore` runs them. "
                  "Compiles are paid before the timed repeats.", "",
                  "| kernel | settings | trials | touches/s | × explore | median s | peak MB |",
                  "|---|---:|---:|---:|---:|---:|---:|"]
        lines += [f"| {r['kernel']} | {r['batch']} | {r['trials']} | {r['per_s']:,.0f} | {r['over_explore']} | "
                  f"{r['median_s']:.2f} | {r['peak_rss_mb']:.0f} |" for r in rs]
        lines.append("")
    lines += ["All runs, appended: `suite.csv`; this run's plot: `throughput.png`.", ""]
    return "\n".join(lines)


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def write(rows: list[dict], out_dir: Path, command: str = "hapjax bench") -> list[Path]:
    """Append rows to OUT/suite.csv (header if new), write OUT/BENCH.md and draw OUT/throughput.png
    from this run."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    f = out_dir / "suite.csv"
    new = not f.exists()
    with f.open("a", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=FIELDS, extrasaction="ignore")   # over_explore: BENCH.md only
        if new:
            w.writeheader()
        w.writerows(rows)
    from hapjax.engine.runner import atomic_write_text

    md = out_dir / "BENCH.md"
    atomic_write_text(md, bench_markdown(rows, command))
    if not any(r["study"] in ("explore", "perception") for r in rows):
        return [f, md]
    png = out_dir / "throughput.png"
    plot(rows, png)
    return [f, md, png]


def plot(rows: list[dict], path: Path) -> None:
    """Throughput against batch size: one panel per study, one line per kernel, baselines flat."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    studies = [s for s in ("explore", "perception") if any(r["study"] == s for r in rows)]
    # each panel's legend to its right, off the points (a kernel's single batch sits mid-panel)
    fig, axes = plt.subplots(1, len(studies), figsize=(8 * len(studies), 4), squeeze=False)
    colours = plt.get_cmap("tab20").colors          # more kernels than the default ten colours
    markers = "osD^vP*Xh<>p"
    for ax, s in zip(axes[0], studies):
        rs = [r for r in rows if r["study"] == s]
        for i, k in enumerate(dict.fromkeys(r["kernel"] for r in rs)):
            kr = sorted((r for r in rs if r["kernel"] == k), key=lambda r: r["batch"])
            if k in ("numpy", "dense"):
                ax.axhline(kr[0]["per_s"], ls="--", lw=1, color="grey" if k == "numpy" else "tab:red",
                           label=f"{k} ({kr[0]['per_s']:,.0f}/s)")
            else:
                ax.plot([r["batch"] for r in kr], [r["per_s"] for r in kr], "-", marker=markers[i % len(markers)],
                        color=colours[(2 * i + (i >= 10)) % 20], label=k)   # dark shades, then light
        ax.set_xscale("log", base=2)
        ax.set_yscale("log")
        ax.set_xlabel("batch (trials per compiled call)" if s == "explore" else "chunk (trials)")
        ax.set_ylabel("touches / s" if s == "explore" else "classified samples / s")
        title = f"exploration, Scenario {rs[0]['scenario']}, {rs[0]['fill']}" if s == "explore" else "perception, 5 samples, λ=0.5"
        ax.set_title(title, fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.02, 1), borderaxespad=0)
    m = rows[0]
    fig.suptitle(f"hapjax bench — {m['processor']}, {m['cpus']} CPUs, jax {m['jax']} ({m['backend']}), "
                 f"median of {m['repeats']}", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
