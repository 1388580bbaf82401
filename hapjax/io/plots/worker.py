"""Figures drawn by helper processes started before JAX is imported.

`hapjax explore` spends about as long importing JAX and running its trials as it then spends
importing matplotlib and drawing its two figures. `start(n)` forks `n` processes while the
command has not imported JAX yet (forking a process that runs XLA's threads is unsafe): each
imports matplotlib and the plotting module at once, beside JAX's import in the command, and then
draws the one figure it is handed, so that the figures are drawn side by side. Where no process
can be forked — JAX already imported (the Python API, the tests), no `fork` on the platform, or
HAPJAX_FIGURE_PROCESSES=0 — `start` returns an object that draws in the calling process instead,
the same calls and the same bytes.

What is handed over is plain NumPy and text (the figures need nothing of JAX). `wait` returns once
every figure is written, and raises the first error a helper met (its type and message).
"""

from __future__ import annotations

import importlib
import os
import sys

from hapjax.errors import HapjaxError


def _call(module: str, name: str, args, kwargs):
    return getattr(importlib.import_module(module), name)(*args, **kwargs)


def plain_scenario(sc):
    """What the figures read of a `Scenario`, as NumPy arrays and its name: a helper unpickles it
    without importing JAX."""
    import types

    import numpy as np

    return types.SimpleNamespace(name=sc.name, **{k: np.asarray(getattr(sc, k))
                                                  for k in ("materials", "start", "task", "benchmark")})


def _serve(conn, modules) -> None:
    """A helper: import what drawing needs, then draw the one job it is sent (None: nothing)."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)     # the command answers an interrupt, and ends us
    try:
        for m in modules:
            importlib.import_module(m)
    except Exception:                    # reported with the job, which imports them again
        pass
    try:
        job = conn.recv()
    except EOFError:                     # the command has gone
        return
    if job is None:
        return
    try:
        _call(*job)
        conn.send(None)
    except BaseException as e:           # noqa: BLE001 - any failure goes back to the command
        conn.send(f"{type(e).__name__}: {e}")


class _InProcess:
    """Draws at once in this process (no helper could be started)."""

    def draw(self, module: str, name: str, *args, **kwargs) -> None:
        _call(module, name, args, kwargs)

    def wait(self) -> None:
        return None


class _Helpers:
    def __init__(self, procs):
        self._procs, self._free, self._busy = procs, list(procs), []

    def draw(self, module: str, name: str, *args, **kwargs) -> None:
        if not self._free:               # more figures than helpers: draw this one here
            _call(module, name, args, kwargs)
            return
        proc, conn = self._free.pop(0)
        conn.send((module, name, args, kwargs))
        self._busy.append((proc, conn))

    def wait(self) -> None:
        errors = []
        for proc, conn in self._busy:
            try:
                msg = conn.recv()
            except EOFError:
                msg = f"the figure process ended (exit code {proc.exitcode})"
            if msg is not None:
                errors.append(msg)
        for _, conn in self._free:       # a helper no figure was left for: nothing to draw
            conn.send(None)
        for proc, conn in self._procs:
            conn.close()
            proc.join(timeout=5)
        self._busy, self._free = [], []
        if errors:
            raise HapjaxError(f"drawing a figure failed: {errors[0]}")


def start(n: int, modules=("matplotlib", "hapjax.io.plots.explore")):
    """`n` helper processes (or an in-process drawer where none can be forked, see the module)."""
    if n < 1 or "jax" in sys.modules or os.environ.get("HAPJAX_FIGURE_PROCESSES", "").strip() == "0":
        return _InProcess()
    import multiprocessing as mp

    try:
        ctx = mp.get_context("fork")
    except ValueError:
        return _InProcess()
    procs = []
    try:
        for _ in range(n):
            mine, theirs = ctx.Pipe()
            p = ctx.Process(target=_serve, args=(theirs, tuple(modules)), daemon=True)
            p.start()
            theirs.close()
            procs.append((p, mine))
    except OSError:                      # no process to be had: draw here
        for p, c in procs:
            c.close()
            p.terminate()
        return _InProcess()
    return _Helpers(procs)
