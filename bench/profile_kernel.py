"""Where the fast kernel's time goes: XLA:CPU's per-kernel times, grouped by stage of the touch.

    python bench/profile_kernel.py [--batch 256] [--batches 8] [--fill nearest] [--out results/bench]

Runs the window kernel on Scenario II under `jax.profiler` with XLA:CPU's per-kernel trace
events (`--xla_cpu_enable_xprof_traceme`), maps every compiled kernel to the stage of the touch
it belongs to (the `jax.named_scope` of `hapjax.engine.kernels.window.step`: sense, update,
select/…, block_start) through the compiled HLO's metadata, and writes PROFILE.md: thread time
per trial-touch by stage, and the largest kernels. One device; the persistent cache off. Thread
times inflate when other processes compete for the cores: profile on an otherwise idle machine.
"""

from __future__ import annotations

import argparse
import collections
import os
import re
import sys
import tempfile
import time
from datetime import datetime, timezone
from pathlib import Path

os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") + " --xla_cpu_enable_xprof_traceme=true").strip()
os.environ.setdefault("HAPJAX_CACHE", "off")

#: kernels PROFILE.md lists by default; with more (`--top`) it also lists their whole scopes
TOP = 12

STAGES = ("sense", "update", "tile_bound", "search_window", "refine", "search_full", "block_start", "setup")


def stage_of(op_name: str) -> str:
    """The innermost stage scope named in an op's metadata, else 'other'."""
    parts = op_name.split("/")
    for p in reversed(parts):
        if p in STAGES:
            return p
    return "other"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batch", type=int, default=256)
    ap.add_argument("--batches", type=int, default=8)
    ap.add_argument("--fill", default="nearest")
    ap.add_argument("--scenario", default="II")
    ap.add_argument("--params", default=None, help="a parameter file (its traced values; default: the paper's)")
    ap.add_argument("--out", default="results/bench")
    ap.add_argument("--top", type=int, default=TOP, help="how many of the largest kernels to list")
    ap.add_argument("--hlo", default=None, help="also write the compiled HLO text to this file")
    a = ap.parse_args(argv)

    import dataclasses

    import jax
    import numpy as np

    import hapjax
    from hapjax.engine.kernels import broadcast_params, run_batch, trial_keys

    tab = hapjax.load_table()
    sc = dataclasses.replace(hapjax.load_scenario(a.scenario, tab), name="")
    cfg = hapjax.ExploreConfig(reading=a.fill, horizon=100)
    from hapjax.studies.params_file import explore_params, load_params

    p = broadcast_params(explore_params(load_params(a.params)) if a.params else hapjax.ExploreParams(), a.batch)
    keys = [trial_keys(0, np.arange(i * a.batch, (i + 1) * a.batch)) for i in range(a.batches)]
    compiled = run_batch.lower(tab, sc, p, keys[0], cfg, False, "fast", None).compile()
    hlo = compiled.as_text()
    if a.hlo:
        Path(a.hlo).write_text(hlo)
    meta = {}
    for m in re.finditer(r"^\s*(?:ROOT )?%?([\w.\-]+) = [^\n]*?metadata=\{op_name=\"([^\"]*)\"", hlo, re.M):
        meta[m.group(1)] = m.group(2)
    jax.block_until_ready(compiled(tab, sc, p, keys[0]))
    with tempfile.TemporaryDirectory() as tmp:
        jax.profiler.start_trace(tmp)
        t0 = time.perf_counter()
        touches = sum(int(np.asarray(compiled(tab, sc, p, k).l).sum()) for k in keys)
        wall = time.perf_counter() - t0
        jax.profiler.stop_trace()
        pb = next(Path(tmp).rglob("*.xplane.pb"))
        prof = jax.profiler.ProfileData.from_file(str(pb))
    per_kernel = collections.Counter()
    for plane in prof.planes:
        for line in plane.lines:
            for ev in line.events:
                # control flow (while, conditional, call) spans the kernels inside it: leaves only
                if ev.name in meta and not re.match(r"(while|conditional|cond|call)\b", ev.name):
                    per_kernel[ev.name] += ev.duration_ns
    if not per_kernel:
        sys.exit("no XLA kernel events found in the trace (is --xla_cpu_enable_xprof_traceme supported?)")
    by_stage = collections.Counter()
    for k, ns in per_kernel.items():
        by_stage[stage_of(meta[k])] += ns
    total = sum(by_stage.values())
    us = lambda ns: ns / 1e3 / touches  # noqa: E731  µs of thread time per trial-touch
    stamp = datetime.now(timezone.utc).isoformat(timespec="seconds")
    cpu = next((ln.split(":", 1)[1].strip() for ln in Path("/proc/cpuinfo").read_text().splitlines()
                if ln.startswith("model name")), "unknown CPU") if Path("/proc/cpuinfo").exists() else "unknown CPU"
    lines = [
        "# Profile of the fast kernel", "",
        f"Written by `python bench/profile_kernel.py --batch {a.batch} --batches {a.batches} --fill {a.fill} "
        f"--scenario {a.scenario}{' --params ' + a.params if a.params else ''}` on {stamp[:10]} ({stamp}); {cpu}, {os.cpu_count()} CPUs, jax "
        f"{jax.__version__}, one device. {touches:,} touches in {wall:.2f} s of wall under the profiler "
        f"({touches / wall:,.0f} touches/s; the profiler slows the kernel). Thread time per trial-touch: "
        f"{us(total):.2f} µs in {len(per_kernel)} XLA kernels.", "",
        "| stage of the touch | µs per trial-touch | share |", "|---|---:|---:|"]
    for s, ns in sorted(by_stage.items(), key=lambda kv: -kv[1]):
        lines.append(f"| {s} | {us(ns):.3f} | {100 * ns / total:.0f} % |")
    lines += ["", "The largest kernels:", "", "| kernel | stage | µs per trial-touch | op |", "|---|---|---:|---|"]
    for k, ns in per_kernel.most_common(a.top):
        op = meta[k].split("/")[-1]
        lines.append(f"| `{k}` | {stage_of(meta[k])} | {us(ns):.3f} | `{op}` |")
    if a.top > TOP:     # the ops' whole scope, for finding a kernel in the code
        lines += ["", "Their scopes:", ""] + [f"- `{k}`: `{meta[k]}`" for k, _ in per_kernel.most_common(a.top)]
    text = "\n".join(lines) + "\n"
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "PROFILE.md").write_text(text)
    print(text)
    print(f"wrote {out / 'PROFILE.md'}")


if __name__ == "__main__":
    main()
