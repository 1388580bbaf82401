"""`hapjax.io.plots.worker`: figures drawn by helper processes forked before JAX is imported give
the bytes of figures drawn in the process itself, and a helper's failure reaches the command.

The check runs in a fresh interpreter without JAX (the test process has imported it, and there
`start` draws in the process: checked here too).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from hapjax.io.plots import worker

SCRIPT = textwrap.dedent(r"""
    import sys, types
    from pathlib import Path
    import numpy as np
    from hapjax.errors import HapjaxError
    from hapjax.io.plots import worker

    out = Path(sys.argv[1])
    figures = worker.start(2)
    assert type(figures).__name__ == "_Helpers", type(figures)
    m = np.ones((12, 9, 1), np.int32); m[6:] = 2
    bench = np.zeros(m.shape, bool); bench[5:7] = True
    sc = types.SimpleNamespace(name="t", materials=m, start=np.array([0, 0, 0]), task=np.array([1, 2]),
                               benchmark=bench)
    counts = np.arange(m.size).reshape(m.shape) % 5
    path = np.stack([np.arange(10) % 12, np.arange(10) % 9, np.zeros(10, int)], 1)
    def draw(d, where):
        d.draw("hapjax.io.plots.explore", "figure_scenarios", [sc], where / "s.png", counts=[counts],
               fill_label="(x, 3 trials)", names=None, trials=3)
        d.draw("hapjax.io.plots.explore", "figure_path", sc, path, 10, where / "p.png", title="t")
        d.wait()
    for d in ("helpers", "here"):
        (out / d).mkdir()
    draw(figures, out / "helpers")
    assert "jax" not in sys.modules
    draw(worker._InProcess(), out / "here")
    spare = worker.start(2)                  # one figure for two helpers: the other one ends too
    (out / "spare").mkdir()
    spare.draw("hapjax.io.plots.explore", "figure_path", sc, path, 10, out / "spare" / "p.png", title="t")
    spare.wait()
    assert not spare._proc.is_alive()        # and it waited for the helper it forked
    bad = worker.start(1)
    bad.draw("hapjax.io.plots.explore", "figure_path", sc, path, 10, out / "missing" / "p.png")
    try:
        bad.wait()
    except HapjaxError as e:
        print("ERROR", e)
    import os
    os.environ["HAPJAX_FIGURE_PROCESSES"] = "0"
    assert isinstance(worker.start(2), worker._InProcess)     # told to draw here, JAX or not
""")


def test_helpers_draw_the_bytes_drawn_in_process_and_report_failures(tmp_path):
    r = subprocess.run([sys.executable, "-c", SCRIPT, str(tmp_path)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "spare" / "p.png").read_bytes() == (tmp_path / "here" / "p.png").read_bytes()
    for name in ("s.png", "p.png"):
        a, b = (tmp_path / "helpers" / name).read_bytes(), (tmp_path / "here" / name).read_bytes()
        assert len(a) > 1000 and a == b, name
    err = [x for x in r.stdout.splitlines() if x.startswith("ERROR")]
    assert len(err) == 1 and "drawing a figure failed" in err[0] and "missing" in err[0], r.stdout


def test_with_jax_imported_figures_are_drawn_in_process():
    assert "jax" in sys.modules                      # conftest imports it
    assert isinstance(worker.start(2), worker._InProcess)


KILLED = textwrap.dedent(r"""
    import time
    from hapjax.io.plots import worker

    figures = worker.start(2)
    pid = figures._proc.pid
    kids = []
    for _ in range(400):      # the first helper forks the second once matplotlib is imported
        kids = open(f"/proc/{pid}/task/{pid}/children").read().split()
        if kids:
            break
        time.sleep(0.05)
    print(pid, *kids, flush=True)
    time.sleep(120)           # killed here, before any figure was sent
""")


def _ended(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] == "Z"    # a zombie has ended
    except FileNotFoundError:
        return True


@pytest.mark.skipif(not os.path.exists(f"/proc/{os.getpid()}/task/{os.getpid()}/children"),
                    reason="needs Linux's /proc/PID/task/PID/children")
def test_a_killed_command_leaves_no_helper_waiting():
    """SIGKILL of the command (no figure sent, no clean-up run): both helpers see the end of
    their pipe and exit, instead of waiting for a figure for ever."""
    p = subprocess.Popen([sys.executable, "-c", KILLED], stdout=subprocess.PIPE, text=True)
    try:
        pids = [int(x) for x in p.stdout.readline().split()]
    finally:
        p.kill()
        p.wait()
    assert len(pids) == 2, pids
    deadline = time.monotonic() + 20
    while not all(_ended(q) for q in pids) and time.monotonic() < deadline:
        time.sleep(0.1)
    left = [q for q in pids if not _ended(q)]
    for q in left:
        os.kill(q, signal.SIGKILL)
    assert left == []
