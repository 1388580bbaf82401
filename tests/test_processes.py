"""Sweeps over several JAX processes: two real processes on localhost (jax.distributed with a
127.0.0.1 coordinator, CPU collectives by gloo) give the bytes of one process; killed mid-run,
rerunning both resumes to the same bytes. Every wait is bounded by a timeout."""

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from hapjax.engine import processes
from hapjax.errors import HapjaxError

REPO = Path(__file__).resolve().parents[1]
TIMEOUT = 240          # seconds for any one command; a hung process fails the test instead
# A study file with one confusion sweep (it compiles in a second or two): 2 × 2 settings of
# 6 trials × 10 materials = 240 items, in chunks of CHUNK items.
STUDY = """studies:
  rec:
    study: confusion
    trials: 6
    chunk: {chunk}
    settings: {{noise: [0, 0.5], samples: [1, 3]}}
"""


def files_of(d: Path) -> dict:
    return {p.relative_to(d).as_posix(): p.read_bytes() for p in sorted(d.rglob("*"))
            if p.is_file() and p.name != "provenance.json" and ".chunks" not in p.parts}


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def env(tmp_path_factory):
    e = dict(os.environ)
    e.update(XLA_FLAGS="--xla_force_host_platform_device_count=1", JAX_PLATFORMS="cpu",
             PYTHONPATH=str(REPO) + os.pathsep + e.get("PYTHONPATH", ""),
             HAPJAX_CACHE=str(tmp_path_factory.mktemp("xla")), HAPJAX_CONNECT_TIMEOUT="60",
             HAPJAX_BARRIER_TIMEOUT="120", HAPJAX_DISTRIBUTED="off")
    return e


def start(argv, env, out, port=None, k=None, p=2):
    extra = [] if port is None else ["--coordinator", f"127.0.0.1:{port}", "--num-processes",
                                     str(p), "--process-id", str(k)]
    return subprocess.Popen([sys.executable, "-m", "hapjax", *argv, "--out", str(out), *extra],
                            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


def finish(procs):
    """Wait for every process (bounded); kill all on a timeout and fail."""
    deadline = time.time() + TIMEOUT
    errs = []
    try:
        for pr in procs:
            _, err = pr.communicate(timeout=max(1, deadline - time.time()))
            errs.append(err)
    except subprocess.TimeoutExpired:
        for pr in procs:
            pr.kill()
        pytest.fail(f"a process did not finish within {TIMEOUT} s")
    for pr, err in zip(procs, errs):
        assert pr.returncode == 0, err
    return errs


def run_two(argv, env, out):
    port = free_port()
    return finish([start(argv, env, out, port, k) for k in (0, 1)])


def study_argv(folder: Path, chunk: int) -> list:
    f = folder / f"chunk{chunk}" / "study.yaml"     # the file's stem names the study
    f.parent.mkdir(exist_ok=True)
    f.write_text(STUDY.format(chunk=chunk))
    return ["study", str(f), "--quiet"]


@pytest.fixture(scope="module")
def reference(env, tmp_path_factory):
    """One process, chunks of 25 items (the files do not depend on the chunk size)."""
    d = tmp_path_factory.mktemp("one")
    finish([start(study_argv(d, 25), env, d / "out")])
    return d / "out"


def test_two_processes_write_the_bytes_of_one(reference, env, tmp_path):
    two = tmp_path / "two"
    run_two(study_argv(tmp_path, 25), env, two)
    assert files_of(two) == files_of(reference) and "rec/results.csv" in files_of(two)
    prov = json.loads((two / "rec" / "provenance.json").read_text())
    assert prov["processes"] == 2 and prov["process_count"] == 2
    # 10 chunks; chunk i ran on process i % 2, listed in that process's own manifest
    assert prov["chunks_per_process"] == [5, 5]
    for k in (0, 1):
        man = json.loads((two / "rec" / ".chunks" / f"manifest.p{k}.json").read_text())
        assert man["done"] == list(range(k, 10, 2)) and man["process"] == [k, 2]
    assert json.loads((two / "provenance.json").read_text())["processes"] == 2
    single = json.loads((reference / "rec" / "provenance.json").read_text())
    assert single["processes"] == 1 and single["chunks_per_process"] == [10]


@pytest.mark.slow   # two processes giving one process's bytes stays in the default run
def test_kill_one_process_then_rerun_both_resumes(reference, env, tmp_path):
    """120 chunks of 2 items (each written and fsynced with its manifest): process 1 is killed
    after its first chunk, process 0 then stopped; rerunning both computes only the missing
    chunks and gives the bytes of one process."""
    out = tmp_path / "killed"
    argv = study_argv(tmp_path, 2)
    port = free_port()
    procs = [start(argv, env, out, port, k) for k in (0, 1)]
    man1 = out / "rec" / ".chunks" / "manifest.p1.json"
    deadline = time.time() + TIMEOUT
    try:
        while time.time() < deadline and all(p.poll() is None for p in procs):
            try:
                if json.loads(man1.read_text())["done"]:
                    break
            except (OSError, ValueError, KeyError):
                pass
            time.sleep(0.001)
        procs[1].send_signal(signal.SIGKILL)   # process 1 dies mid-run...
        procs[1].wait(timeout=30)
    finally:
        procs[0].kill()                         # ...and the survivor is stopped too
        procs[0].wait(timeout=30)
    assert procs[1].returncode == -signal.SIGKILL, procs[1].stderr.read()
    done = set()
    for p in (out / "rec" / ".chunks").glob("manifest.p*.json"):
        done |= set(json.loads(p.read_text())["done"])
    assert done and len(done) < 120, sorted(done)
    assert not (out / "rec" / "results.csv").exists()
    run_two(argv, env, out)
    assert files_of(out) == files_of(reference)
    prov = json.loads((out / "rec" / "provenance.json").read_text())
    assert sum(prov["chunks_per_process"]) == 120 - len(done)   # nothing computed twice
    assert not list(out.rglob(".*.tmp"))


# ------------------------------------------------------------------ options, no processes started

@pytest.mark.parametrize("args, needle", [
    (("h:1", None, None), "missing --num-processes, --process-id"),
    ((None, 2, None), "missing --coordinator, --process-id"),
    (("localhost", 2, 0), "HOST:PORT"),
    (("h:99999", 2, 0), "HOST:PORT"),
    (("h:1", "two", 0), "--num-processes='two' is not an integer"),
    (("h:1", 0, 0), "must be >= 1"),
    (("h:1", 2, 2), "--process-id=2 must be in 0..1"),
])
def test_process_options_are_checked(args, needle):
    with pytest.raises(HapjaxError, match=needle.replace("(", r"\(").replace(".", r"\.")):
        processes.check_args(*args)
    assert processes.check_args(None, None, None) == (None, None, None)
    assert processes.check_args(" 10.0.0.1:4321", "3", "2") == ("10.0.0.1:4321", 3, 2)


def test_cli_process_options_one_line_exit_2(tmp_path, capsys):
    from hapjax.io.cli import main

    rc = main(["sweep", "--study", "confusion", "--trials", "3", "--out", str(tmp_path / "o"), "--num-processes", "2"])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "--coordinator" in err
    assert not (tmp_path / "o").exists()


def test_cluster_detection():
    assert not processes.cluster_detected({})
    assert not processes.cluster_detected({"SLURM_NTASKS": "4"})       # an allocation, no step
    assert processes.cluster_detected({"SLURM_STEP_ID": "0", "SLURM_STEP_NUM_TASKS": "4"})
    assert not processes.cluster_detected({"SLURM_STEP_ID": "0", "SLURM_STEP_NUM_TASKS": "1"})
    assert processes.cluster_detected({"OMPI_COMM_WORLD_SIZE": "2"})
    assert not processes.cluster_detected({"OMPI_COMM_WORLD_SIZE": "2", "HAPJAX_DISTRIBUTED": "off"})
