"""Running a sweep: chunks through the compiled kernels on the local devices, resume and provenance."""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np

from hapjax.engine.devices import batch_mesh, replicate, shard_batch
from hapjax.engine.streams import stream_index
from hapjax.model.params import ExploreParams
from hapjax.studies.sweep.outputs import write_outputs
from hapjax.studies.sweep.plan import Plan, plan_sweep
from hapjax.studies.sweep.spec import DEFAULT_CHUNK, EXPLORE_FIELDS, SweepSpec

# ============================================================================ compute

def _keys2(seed: int, a: np.ndarray, b: np.ndarray):
    """(B,) keys fold_in(fold_in(key(seed), a), b) (`hapjax.engine.keys.fold_keys`)."""
    from hapjax.engine.keys import fold_keys

    return fold_keys(seed, a, b)


def _keys3(seed: int, a, b, c):
    """(B,) keys fold_in(fold_in(fold_in(key(seed), a), b), c) (`hapjax.engine.keys.fold_keys`)."""
    from hapjax.engine.keys import fold_keys

    return fold_keys(seed, a, b, c)


class Executor:
    """Runs chunks of a plan on the local devices (one compile per group shape)."""

    def __init__(self, plan: Plan):
        self.plan = plan
        self.mesh = batch_mesh(plan.n_devices)     # None on one device, as in `simulate`
        self.table = replicate(plan.table, self.mesh)
        # `Scenario.name` is static pytree data: blank it so same-shape scenarios share a compile
        self.scenarios = [replicate(dataclasses.replace(s, name=""), self.mesh) for s in plan.scenarios]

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
        import jax
        import jax.numpy as jnp

        from hapjax.engine import cache
        from hapjax.model.config import ExploreConfig
        from hapjax.studies.simulate import check_finite_maps

        p = self.plan
        g, n, sid, _, t = self.items(i)
        sc, reading, tie, policy = p.groups[g].key
        params = ExploreParams(**{f: jnp.asarray(p.values[f][sid]) for f in EXPLORE_FIELDS})
        keys = _keys2(p.spec.seed, stream_index(p.spec.streams, sid), t)
        params, keys = shard_batch((params, keys), self.mesh)
        config = ExploreConfig(reading, tie=tie, horizon=p.horizon, policy=policy)
        res = cache.run_batch(self.table, self.scenarios[sc], params, keys, config=config, mesh=self.mesh)
        check_finite_maps(jax.tree_util.tree_map(lambda x: np.asarray(x)[:n], res), config, t[:n])
        return {"l": np.asarray(res.l, np.int32)[:n],
                "gamma": np.asarray(res.gamma, np.float32)[:n],
                "gamma_per_l": np.asarray(res.gamma_per_l, np.float32)[:n],
                "covered": np.asarray(res.covered, np.bool_)[:n]}

    def _confusion(self, i: int) -> dict:
        import jax.numpy as jnp

        from hapjax.engine import classify

        p = self.plan
        _, n, sid, m, t = self.items(i)
        noise = jnp.asarray(p.values["noise"][sid])
        mats = jnp.asarray(m, jnp.int32)
        keys = _keys3(p.spec.seed, stream_index(p.spec.streams, sid), m, t)
        mats, noise, keys = shard_batch((mats, noise, keys), self.mesh)
        dec = classify.classify_batch(self.table, mats, noise, keys, p.n_samples)
        return {"decided": np.asarray(dec, np.int32)[:n]}



# ============================================================================ run

def prepare_sweep(spec: SweepSpec, out, chunk: int | None = DEFAULT_CHUNK, overwrite: bool = False,
                  n_devices: int | None = None, *, coordinator: str | None = None,
                  num_processes: int | None = None, process_id: int | None = None):
    """Plan a sweep (`plan_sweep`) and check its output folder, writing nothing.

    `coordinator`, `num_processes`, `process_id` (all three or none) first join this process to
    a run over several JAX processes (`hapjax.engine.processes.join`); each then computes the
    chunks i with i % num_processes == process_id.

    Returns:
      (plan, store) ready for `execute`.
    """
    from hapjax.engine.processes import join
    from hapjax.engine.runner import ChunkStore

    pi, pc = join(coordinator, num_processes, process_id)
    plan = plan_sweep(spec, chunk, n_devices)
    store = ChunkStore(Path(out), plan.config, n_chunks=len(plan.chunks), chunk_size=plan.chunk,
                       process_index=pi, process_count=pc)
    store.check(overwrite)
    return plan, store


def execute(plan: Plan, store, overwrite: bool = False, quiet: bool = False,
            desc: str | None = None, draw=None) -> Path:
    """Run this process's pending chunks, then (process 0, once all are done) write results,
    trials, the figure (`draw.sweep`, when `draw` is given: `hapjax.io.draw.DRAW`) and
    provenance; every process returns once the outputs are written."""
    from hapjax.engine import runner

    t0 = time.time()
    store.prepare(overwrite)
    if store.pending():
        runner.run_chunks(store, Executor(plan), plan.chunk_size, progress=not quiet, desc=desc)
    store.sync()
    out = store.out
    if store.process_index == 0:
        rows = write_outputs(plan, store, out)
        if draw is not None and "plot" in plan.spec.outputs:
            draw.sweep(plan, rows, out)
        runner.write_provenance(out, runner.provenance(
            store.hash, plan.spec.seed, time.time() - t0,
            {"streams": plan.spec.streams, "keys": plan.config["keys"],
             "chunk": plan.chunk, "chunk_shape": plan.pad, "chunks": len(plan.chunks),
             "groups": len(plan.groups), "processes": store.process_count,
             "chunks_per_process": store.chunks_per_process()}))
    runner.barrier(f"hapjax-written-{store.hash[:12]}", store.process_count)
    return out


def run_sweep(spec: SweepSpec, out, chunk: int | None = DEFAULT_CHUNK, quiet: bool = False,
              overwrite: bool = False, n_devices: int | None = None, *,
              coordinator: str | None = None, num_processes: int | None = None,
              process_id: int | None = None, draw=None) -> Path:
    """Validate, run (or resume) and write one sweep into folder `out`, each chunk sharded over
    `n_devices` local devices (default: all; the files do not depend on it).

    With `coordinator="HOST:PORT"`, `num_processes=P`, `process_id=k` (all three or none; call
    it once in each of the P processes, before this process uses JAX) the chunks are split over
    the processes, i % P == k, and process 0 writes the outputs: the same files as one process.
    `draw`: the io layer's drawer for line.png / heatmap.png (`hapjax.sweep` passes it; None:
    data only).
    """
    plan, store = prepare_sweep(spec, out, chunk, overwrite, n_devices, coordinator=coordinator,
                                num_processes=num_processes, process_id=process_id)
    return execute(plan, store, overwrite=overwrite, quiet=quiet, draw=draw)
