"""Figures drawn by helper processes started before JAX is imported.

`hapjax explore` spends about as long importing JAX and running its trials as it then spends
importing matplotlib and drawing its two figures. `start(n)` forks one process while the command
has not imported JAX yet (forking a process that runs XLA's threads is unsafe): it imports
matplotlib and the plotting module at once, beside JAX's import in the command, then forks the
other `n - 1` helpers (they inherit the imports), and each draws the one figure it is handed, so
that the figures are drawn side by side. Where no process can be forked — JAX already imported
(the Python API, the tests), no `fork` on the platform, or HAPJAX_FIGURE_PROCESSES=0 — `start`
returns an object that draws in the calling process instead, the same calls and the same bytes.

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


def _draw_one(conn) -> None:
    """Draw the one job sent on `conn` (None: nothing) and answer None or the error."""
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


def _serve(conns, modules, command_ends=()) -> None:
    """The helper the command forked: import what drawing needs, then fork one more helper per
    further pipe (it inherits the imports instead of paying for them again: on a machine of a few
    cores that import would compete with the command's own), and draw this pipe's job.
    `command_ends`: the command's ends of the pipes, which the fork copied here: closed at once,
    so that a command that is killed leaves its helpers an end of file, not a wait for ever."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)     # the command answers an interrupt, and ends us
    for c in command_ends:
        c.close()
    try:
        for m in modules:
            importlib.import_module(m)
    except Exception:                    # reported with the job, which imports them again
        pass
    children, mine = [], [conns[0]]
    for i, conn in enumerate(conns[1:], 1):
        try:
            pid = os.fork()
        except OSError:                  # no process to be had: this one draws that job too
            mine.append(conn)
            continue
        if pid == 0:                     # the new helper: its own pipe only
            try:
                for j, other in enumerate(conns):
                    if j != i:
                        other.close()
                _draw_one(conn)
            finally:
                os._exit(0)
        children.append(pid)
        conn.close()
    for conn in mine:
        _draw_one(conn)
    for pid in children:
        os.waitpid(pid, 0)


class _InProcess:
    """Draws at once in this process (no helper could be started)."""

    def draw(self, module: str, name: str, *args, **kwargs) -> None:
        _call(module, name, args, kwargs)

    def wait(self) -> None:
        return None


class _Helpers:
    def __init__(self, proc, conns):
        self._proc, self._conns, self._free, self._busy = proc, conns, list(conns), []

    def draw(self, module: str, name: str, *args, **kwargs) -> None:
        if not self._free:               # more figures than helpers: draw this one here
            _call(module, name, args, kwargs)
            return
        conn = self._free.pop(0)
        conn.send((module, name, args, kwargs))
        self._busy.append(conn)

    def wait(self) -> None:
        errors = []
        for conn in self._busy:
            try:
                msg = conn.recv()
            except EOFError:
                msg = "the figure process ended before it answered"
            if msg is not None:
                errors.append(msg)
        for conn in self._free:          # a helper no figure was left for: nothing to draw
            conn.send(None)
        for conn in self._conns:
            conn.close()
        self._proc.join(timeout=5)       # it waits for the helpers it forked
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
    pipes = [ctx.Pipe() for _ in range(n)]
    proc = ctx.Process(target=_serve, args=([theirs for _, theirs in pipes], tuple(modules),
                                            [mine for mine, _ in pipes]), daemon=True)
    try:
        proc.start()
    except OSError:                      # no process to be had: draw here
        for mine, theirs in pipes:
            mine.close()
            theirs.close()
        return _InProcess()
    for _, theirs in pipes:
        theirs.close()
    return _Helpers(proc, [mine for mine, _ in pipes])
