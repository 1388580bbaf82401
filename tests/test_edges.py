"""The CLI at its edges: generated inputs end in exit 0 or 2, never a traceback, and leave either
complete outputs or none; a chunk write that fails (ENOSPC) stops with one line, keeps the
finished chunks and resumes to the same bytes."""

import errno
import itertools
import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from hapjax.engine import runner
from hapjax.io.cli import main


def run_cli(argv, capsys):
    """Exit code and stderr of the CLI in this process; any exception but SystemExit fails."""
    try:
        rc = main([str(a) for a in argv])
    except SystemExit as e:          # argparse: usage errors exit 2 with one line
        rc = e.code
    err = capsys.readouterr().err
    return rc, err


def assert_one_line_or_ok(rc, err):
    assert rc in (0, 2), (rc, err)
    assert "Traceback" not in err, err
    if rc == 2:
        lines = [ln for ln in err.splitlines() if ln.strip()]
        assert len(lines) == 1 and lines[0].startswith("hapjax: error: "), err


# ------------------------------------------------------------------ --out and small grids

def test_out_that_cannot_be_a_folder(tmp_path, capsys):
    f = tmp_path / "somefile"
    f.write_text("x")
    cases = [["sweep", "--study", "confusion", "--trials", "2"], ["confusion", "--trials", "2"],
             ["explore", "--scenario", "II", "--trials", "1", "--max-touches", "2"],
             ["reproduce", "--quick"]]
    for argv, out in itertools.product(cases, (f, f / "sub")):
        rc, err = run_cli(argv + ["--quiet", "--out", out], capsys)
        assert rc == 2 and err.count("\n") == 1 and "not a folder" in err, (argv, err)
    assert f.read_text() == "x" and sorted(tmp_path.iterdir()) == [f]


@pytest.mark.parametrize("shape", [(2, 1, 1), (1, 4, 1)])
def test_grids_below_three_run_with_every_figure(tmp_path, capsys, shape):
    m = np.ones(shape, np.int32)
    m.reshape(-1)[len(m.reshape(-1)) // 2:] = 2
    np.save(tmp_path / "m.npy", m)
    out = tmp_path / "o"
    rc, err = run_cli(["explore", "--scenario", tmp_path / "m.npy", "--start", "0,0,0", "--task",
                       "M1,M2", "--trials", "2", "--max-touches", "3", "--quiet", "--out", out], capsys)
    assert rc == 0, err
    for name in ("trials.csv", "table2.csv", "summary.json", "scenario.png", "path_trial0.png"):
        assert (out / name).stat().st_size > 0, name


# ------------------------------------------------------------------ a chunk write fails

def test_chunk_write_fails_then_resumes(tmp_path, capsys, monkeypatch):
    argv = ["sweep", "--study", "confusion", "--trials", "4", "--set", "noise=0,0.5",
            "--chunk", "10", "--quiet"]
    rc, err = run_cli(argv + ["--out", tmp_path / "ref"], capsys)
    assert rc == 0, err
    real = runner.atomic_write_bytes

    def full_disk(path, data):
        if Path(path).name == "chunk_000003.npy":
            raise OSError(errno.ENOSPC, "No space left on device", str(path))
        return real(path, data)

    monkeypatch.setattr(runner, "atomic_write_bytes", full_disk)
    out = tmp_path / "run"
    rc, err = run_cli(argv + ["--out", out], capsys)
    assert rc == 2 and err.count("\n") == 1 and "No space left on device" in err, err
    assert "3 finished chunks are kept" in err and "rerun the same command" in err
    man = json.loads((out / ".chunks" / "manifest.json").read_text())
    assert man["done"] == [0, 1, 2] and man["n_chunks"] == 8
    assert sorted(p.name for p in (out / ".chunks").glob("chunk_*")) == [
        f"chunk_00000{i}.npy" for i in range(3)]
    assert not (out / "results.csv").exists() and not list(out.rglob("*.tmp"))
    monkeypatch.setattr(runner, "atomic_write_bytes", real)     # the disk has room again
    rc, err = run_cli(argv + ["--out", out], capsys)
    assert rc == 0, err

    def files(d):
        return {p.relative_to(d): p.read_bytes() for p in d.rglob("*") if p.is_file()
                and p.name != "provenance.json" and ".chunks" not in p.parts}

    assert files(out) == files(tmp_path / "ref")
    assert json.loads((out / "provenance.json").read_text())["chunks_per_process"] == [5]


# ------------------------------------------------------------------ generated inputs

NAMES = st.sampled_from(["felt", "steel", "Felt", "M1", "M2", "cork", "", "a b"])
NUMBER = st.sampled_from([1.0, 0.5, 2.5, 0.0, -1.0, math.nan, math.inf, "soft"])
ROW = st.fixed_dictionaries({"name": NAMES, "mu_E": NUMBER, "sigma_E": NUMBER, "mu_C": NUMBER,
                             "sigma_C": NUMBER})
GOOD_ROW = st.fixed_dictionaries({"name": st.just(""), "mu_E": st.sampled_from([1.0, 2.0, 3.5]),
                                  "sigma_E": st.sampled_from([0.3, 0.6]),
                                  "mu_C": st.sampled_from([0.5, 1.5, 4.0]),
                                  "sigma_C": st.sampled_from([0.2, 0.9])})


@st.composite
def tables(draw):
    """None (the shipped table), a valid table of 2..4 materials, or rows as drawn."""
    kind = draw(st.sampled_from(["default", "default", "valid", "drawn"]))
    if kind == "default":
        return None
    if kind == "valid":
        rows = draw(st.lists(GOOD_ROW, min_size=2, max_size=4))
        return [dict(r, name=f"mat{i}") for i, r in enumerate(rows)]
    return draw(st.lists(ROW, min_size=0, max_size=4))


@st.composite
def npy_maps(draw):
    shape = draw(st.sampled_from([(2, 1, 1), (1, 4, 1), (3, 2, 1), (2, 2), (0, 3, 1), (2, 1, 1, 1)]))
    dtype = draw(st.sampled_from(["int8", "int16", "int32", "int64", "uint8", "float32", "bool"]))
    n = int(np.prod(shape))
    vals = draw(st.lists(st.sampled_from([1, 1, 2, 2, 2, 0, 3, 11]), min_size=n, max_size=n))
    return np.array(vals).reshape(shape).astype(dtype)


VALUE = st.sampled_from(["0", "0.5", "1", "2", "3", "-1", "nan", "x", "1.5", "0:1:3", ""])


@st.composite
def cases(draw):
    """(kind, argv without --out, files to write {name: content}, outputs expected on exit 0)."""
    kind = draw(st.sampled_from(["materials", "explore", "explore", "confusion", "sweep", "sweep", "study"]))
    files, argv = {}, []
    table = draw(tables())
    if table is not None:
        files["t.yaml"] = {"materials": table}
        argv_t = ["--materials", "t.yaml"]
    else:
        argv_t = []
    if kind == "materials":
        return kind, ["materials"] + argv_t, files, []
    if kind == "explore":
        files["m.npy"] = draw(npy_maps())
        start = draw(st.sampled_from(["0,0,0", "0,0,0", "1,0,0", "0,3,0", "5,5,5", "0,0"]))
        task = draw(st.sampled_from(["M1,M2", "M2,M1", "M1,M2", "M1,M1", "M1,M9", "mat0,mat1"]))
        argv = ["explore", "--scenario", "m.npy", "--start", start, "--task", task, "--trials",
                draw(st.sampled_from(["2", "2", "0"])), "--max-touches", "3", "--chunk", "2"] + argv_t
        return kind, argv, files, ["trials.csv", "table2.csv", "summary.json", "scenario.png",
                                   "path_trial0.png"]
    if kind == "confusion":
        samples = draw(st.sampled_from(["1", "1,3", "1,3", "0", "2,2", "x"]))
        argv = ["confusion", "--trials", draw(st.sampled_from(["3", "3", "0", "x", "2.5"])),
                "--samples", samples, "--noise", draw(VALUE)] + argv_t
        ks = [int(s) - 1 for s in samples.split(",") if s.isdigit()]
        return kind, argv, files, [f"confusion_k{k}.csv" for k in ks] + [
            "recognition.csv", "recognition.json", "materials.csv", "gaussians.png"]
    if kind == "sweep":
        argv = ["sweep", "--study", draw(st.sampled_from(["confusion", "confusion", "nope"])),
                "--trials", draw(st.sampled_from(["2", "2", "0", "x"])),
                "--set", f"{draw(st.sampled_from(['noise', 'samples', 'beta', 'bogus']))}={draw(VALUE)}",
                "--seed", draw(st.sampled_from(["0", "0", "3", "-1", "x"]))] + argv_t
        return kind, argv, files, ["results.csv", "config.yaml", "provenance.json", "trials"]
    sub = {"study": draw(st.sampled_from(["confusion", "explore", "x"])),
           "trials": draw(st.sampled_from([2, 0, "x"])),
           "settings": {draw(st.sampled_from(["noise", "samples", "alpha", "zzz"])):
                        draw(st.sampled_from([[0, 0.5], "0:1:2", [1], -1, "x"]))}}
    if sub["study"] == "explore":
        sub["settings"]["max_touches"] = [3]
    if draw(st.booleans()):
        sub[draw(st.sampled_from(["chunk", "seed", "outputs", "typo"]))] = draw(
            st.sampled_from([4, -1, "x", ["results"], None]))
    if table is not None:
        sub["materials"] = "t.yaml"
    name = draw(st.sampled_from(["one", "bad/name", "two"]))
    files["s.yaml"] = draw(st.sampled_from([{"studies": {name: sub}}, {"studies": {}}, [1, 2],
                                            "studies: [\n"]))
    return kind, ["study", "s.yaml"], files, ["config.yaml", "provenance.json", f"{name}/results.csv"]


_n = itertools.count()


@settings(max_examples=40, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(case=cases())
def test_generated_inputs_exit_0_or_2_complete_or_nothing(tmp_path, capsys, monkeypatch, case):
    kind, argv, files, expected = case
    d = tmp_path / f"case{next(_n)}"
    d.mkdir()
    monkeypatch.chdir(d)
    for name, content in files.items():
        if isinstance(content, np.ndarray):
            np.save(name, content)
        elif isinstance(content, str):
            Path(name).write_text(content)
        else:
            Path(name).write_text(yaml.safe_dump(content, sort_keys=False))
    before = sorted(p.name for p in d.iterdir())
    rc, err = run_cli(argv + ["--quiet"] + ([] if kind == "materials" else ["--out", "out"]), capsys)
    event(f"{kind}: exit {rc}")
    assert_one_line_or_ok(rc, err)
    if rc == 2:
        assert sorted(p.name for p in d.iterdir()) == before, (argv, err)   # nothing written
    else:
        for name in expected:
            assert (d / "out" / name).exists(), (argv, name)
