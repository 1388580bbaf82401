"""The executable cache (`hapjax.engine.cache`): a second process loads the kernel a first one
compiled and gets the same bits; a user's reading and HAPJAX_CACHE=off are never kept."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
RUN = """
import sys, numpy as np, jax, hapjax
from hapjax.engine import cache
compiles = []
jax.monitoring.register_event_duration_secs_listener(
    lambda event, duration, **_: compiles.append(1) if event == "/jax/core/compile/backend_compile_duration" else None)
r = hapjax.simulate("I", trials=3, max_touches=6, trace=True, reading=sys.argv[2] if len(sys.argv) > 2 else None,
                   policy=sys.argv[3] if len(sys.argv) > 3 else "pi_tar")
np.savez(sys.argv[1], l=r.l, gamma=r.gamma, path=r.path, e=r.e, c=r.c, active=r.active)
print(len(compiles))
print(cache.stats["last"])
"""


def _run(tmp, cache, out, *extra, executables="1", devices=1, compiles=None):
    env = dict(os.environ, HAPJAX_CACHE=str(cache), HAPJAX_EXECUTABLES=executables, PYTHONPATH=str(REPO),
               JAX_PLATFORMS="cpu", XLA_FLAGS=f"--xla_force_host_platform_device_count={devices}")
    r = subprocess.run([sys.executable, "-c", RUN, str(tmp / out), *extra], env=env, capture_output=True,
                       text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    n, how = r.stdout.strip().splitlines()[-2:]
    if compiles is not None:
        compiles.append(int(n))
    return how, np.load(tmp / out)


@pytest.mark.slow  # two processes and a compile each
def test_second_process_loads_the_executable_and_gets_the_same_bits(tmp_path):
    how1, a = _run(tmp_path, tmp_path / "c", "a.npz")
    how2, b = _run(tmp_path, tmp_path / "c", "b.npz")
    assert (how1, how2) == ("compiled", "disk")
    assert list((tmp_path / "c" / "executables").glob("*.exe"))
    for k in a.files:
        assert a[k].tobytes() == b[k].tobytes(), k


@pytest.mark.slow   # two processes on two devices
def test_a_warm_process_compiles_nothing(tmp_path):
    """The second process loads every program it runs, the kernel and the small ones that make
    its keys and parameters already split over the two devices: XLA compiles nothing."""
    n = []
    _run(tmp_path, tmp_path / "c", "a.npz", devices=2, compiles=n)
    how, _ = _run(tmp_path, tmp_path / "c", "b.npz", devices=2, compiles=n)
    assert how == "disk" and n[0] > 0 and n[1] == 0, n


@pytest.mark.slow   # three processes, a compile in two
def test_an_executable_stored_beside_jax_cache_loads_in_a_third_process(tmp_path):
    """The first process fills only JAX's compilation cache; the second, storing the executable,
    must compile it afresh: re-serialized from JAX's cache, the generic kernel's executable lacked
    kernels in the third process (NOT_FOUND: Function ... not found)."""
    c, generic = tmp_path / "c", ("nearest", "greedy-uncertain")      # a policy: the generic kernel
    how0, a = _run(tmp_path, c, "a.npz", *generic, executables="0")
    how1, _ = _run(tmp_path, c, "b.npz", *generic)
    how2, b = _run(tmp_path, c, "d.npz", *generic)
    assert (how0, how1, how2) == ("jit", "compiled", "disk")
    for k in a.files:
        assert a[k].tobytes() == b[k].tobytes(), k


@pytest.mark.slow   # a third fresh process: the plain jitted call gives those bits too
def test_cache_off_gives_the_same_bits(tmp_path):
    _, a = _run(tmp_path, tmp_path / "c", "a.npz")
    how, c = _run(tmp_path, "off", "c.npz")
    assert how == "jit"
    for k in a.files:
        assert a[k].tobytes() == c[k].tobytes(), k


@pytest.mark.slow   # two more fresh processes; the default run keeps the load-and-compare test
def test_a_corrupt_file_is_compiled_again(tmp_path):
    _run(tmp_path, tmp_path / "c", "a.npz")
    for p in (tmp_path / "c" / "executables").glob("*.exe"):
        p.write_bytes(b"not an executable")
    how, _ = _run(tmp_path, tmp_path / "c", "b.npz")
    assert how == "compiled"


@pytest.mark.slow
def test_user_readings_are_not_kept(tmp_path):
    f = tmp_path / "r.py"
    f.write_text("def f(x, params):\n    return x.omega, x.U\n")
    how, _ = _run(tmp_path, tmp_path / "c", "a.npz", f"{f}:f")
    assert how == "jit"
