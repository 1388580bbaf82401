"""Your own scenarios everywhere: `.npy` maps and shape files in `hapjax sweep` and study files,
`Scenario` objects in `make_spec`, material names and numbers wherever a task is given, and every
bad input one line, exit 2, nothing written.

Every map here has one shape and every run the same horizon, so the runs share one compile.
"""

from __future__ import annotations

import csv

import numpy as np
import pytest
import yaml

from hapjax.engine.runner import config_hash
from hapjax.errors import HapjaxError
from hapjax.io.cli import main
from hapjax.model.scenarios import (
    ScenarioEntry,
    load_scenario,
    make_scenario,
    scenario_entry,
    scenario_sha256,
)
from hapjax.studies.sweep import make_spec, plan_sweep, run_sweep

SHAPE = (8, 10, 1)
SILICONE, WOOD = 7, 9          # 0-based indices of M8, M10
RUN = ["--trials", "2", "--set", "max_touches=8", "--quiet"]


def one_based():
    """Material numbers 1..10 as in an .npy file: silicone (8) below y = 5, wood (10) above."""
    m = np.full(SHAPE, 10, np.int64)
    m[:, :5] = 8
    m[0, 9, 0] = 1
    return m


@pytest.fixture
def npy(tmp_path):
    p = tmp_path / "my_map.npy"
    np.save(p, one_based())
    return str(p)


def cli(argv, capsys):
    rc = main(argv)
    return rc, capsys.readouterr().err


def rows(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def assert_one_line(rc, err, needle, out):
    assert rc == 2, err
    assert err.count("\n") == 1 and err.startswith("hapjax: error:"), err
    assert needle in err, err
    assert len(err) < 400, err
    assert not out.exists()


# ---------------------------------------------------------------- tasks: names and numbers

def test_task_names_numbers_and_indices_agree():
    m = one_based() - 1
    ref = make_scenario(m, (3, 5, 0), (SILICONE, WOOD))   # integers: 0-based, like the map
    for task in [("M8", "M10"), ("silicone", "wood"), "M8,M10", "8,10", ("8", "10")]:
        sc = make_scenario(m, (3, 5, 0), task)
        assert tuple(int(t) for t in sc.task) == (SILICONE, WOOD), task
        assert scenario_sha256(sc) == scenario_sha256(ref)
    # a 1-based map in Python goes through load_scenario, as an .npy file does
    sc = load_scenario(one_based(), start="3,5,0", task=[8, 10])
    np.testing.assert_array_equal(np.asarray(sc.materials), m)
    assert scenario_sha256(sc) == scenario_sha256(ref)


@pytest.mark.parametrize("call,needle", [
    (lambda m: make_scenario(m + 1, (3, 5, 0), (SILICONE, WOOD)), "not a 0-based material index 0..9"),
    (lambda m: make_scenario(m, (3, 5, 0), ("M8", "M99")), "'M99' is out of range"),
    (lambda m: make_scenario(m, (3, 5, 0), (SILICONE, 10)), "0-based indices 0..9"),
    (lambda m: make_scenario(m, (3, 5, 0), ("M8",)), "must name two materials"),
    (lambda m: make_scenario(m, "3,5", (SILICONE, WOOD)), "must be three integers"),
    (lambda m: make_scenario(m.astype(float), (3, 5, 0), (SILICONE, WOOD)), "not an integer type"),
    (lambda m: load_scenario(m, start=(3, 5, 0), task="M8,M10"), "not a material number 1..10"),
    (lambda m: load_scenario(m + 1, task="M8,M10"), "needs a start voxel"),
])
def test_python_errors_are_one_short_line(call, needle):
    with pytest.raises(HapjaxError) as e:
        call(one_based() - 1)
    msg = str(e.value)
    assert needle in msg and "\n" not in msg and len(msg) < 300, msg


def test_shape_file_task_as_numbers(tmp_path):
    p = tmp_path / "user.yaml"
    p.write_text("name: user\nshape: [8, 10, 1]\ntask: [8, 10]\nstart: [4, 4, 0]\nbackground: 10\n"
                 "regions:\n  - material: 8\n    halfspace: {axis: y, below: 5}\n")
    sc = load_scenario(str(p))
    assert tuple(int(t) for t in sc.task) == (SILICONE, WOOD)
    np.testing.assert_array_equal(np.asarray(sc.materials)[:, :5], SILICONE)


# ---------------------------------------------------------------- make_spec: entries and objects

def test_make_spec_takes_a_scenario_with_a_stable_identity():
    m = one_based() - 1
    sc = make_scenario(m, (3, 5, 0), ("M8", "M10"), name="obj")
    spec = make_spec("explore", 2, [("max_touches", 8)], scenarios=[sc])
    assert spec.scenarios == (ScenarioEntry(sc),) and len(repr(spec)) < 1000
    plan = plan_sweep(spec)
    assert plan.scenario_names == ["obj"]
    assert plan.config["inputs_sha256"]["scenario obj"] == scenario_sha256(sc)
    assert plan.config["scenarios_given"]["obj"] == {"from": "a Scenario object", "start": [3, 5, 0],
                                                     "task": ["M8", "M10"]}
    # an equal object (built another way) is the same sweep: resume works; a changed one is not
    same = make_scenario(m.copy(), "3,5,0", "silicone,wood", name="obj")
    h = config_hash(plan.config)
    assert config_hash(plan_sweep(make_spec("explore", 2, [("max_touches", 8)], scenarios=[same])).config) == h
    m2 = m.copy()
    m2[7, 9, 0] = 2
    other = make_scenario(m2, (3, 5, 0), ("M8", "M10"), name="obj")
    assert config_hash(plan_sweep(make_spec("explore", 2, [("max_touches", 8)], scenarios=[other])).config) != h
    moved = make_scenario(m, (3, 4, 0), ("M8", "M10"), name="obj")
    assert config_hash(plan_sweep(make_spec("explore", 2, [("max_touches", 8)], scenarios=[moved])).config) != h


def test_builtin_configs_unchanged_by_entries():
    """A sweep of built-ins and plain files records what it always did (no scenarios_given)."""
    plan = plan_sweep(make_spec("explore", 2, scenarios=["I", {"scenario": "II"}]))
    assert plan.spec.scenarios == ("I", "II") and "scenarios_given" not in plan.config
    assert set(plan.config["inputs_sha256"]) == {"materials"}


@pytest.mark.parametrize("scenarios,needle", [
    ([{"scenario": "I", "strat": [1, 2, 3]}], "unknown key 'strat'"),
    ([{"start": [1, 2, 3]}], "missing key 'scenario'"),
    ([np.zeros((30, 60, 1), np.int32)], "is not a scenario"),
    (["I", {"scenario": "I"}], "'I' is given twice"),
])
def test_make_spec_bad_entries_one_line(scenarios, needle):
    with pytest.raises(HapjaxError) as e:
        make_spec("explore", 2, scenarios=scenarios)
    assert needle in str(e.value) and "\n" not in str(e.value) and len(str(e.value)) < 300


def test_scenario_objects_never_dumped():
    sc = load_scenario("II")
    for call in (lambda: make_spec("explore", 2, scenarios=[sc, sc]),
                 lambda: make_spec("confusion", 2, scenarios=[sc])):
        with pytest.raises(HapjaxError) as e:
            call()
        assert "Scenario 'II' (30×60×1)" in str(e.value) and len(str(e.value)) < 300, str(e.value)
    assert scenario_entry(sc) == scenario_entry(load_scenario("II"))


# ---------------------------------------------------------------- the CLI and study files run them

@pytest.mark.slow  # the study-file sweep of a .npy map stays in the default run
def test_npy_map_sweeps_from_the_cli_like_explore(npy, tmp_path, capsys):
    out = tmp_path / "sw"
    argv = ["sweep", "--study", "explore", "--scenario", npy, "--start", "3,5,0", "--task", "M8,M10",
            "--set", "noise=0.5,0", "--out", str(out), *RUN, "--trials", "4"]
    rc, err = cli(argv, capsys)
    assert rc == 0, err
    res = rows(out / "results.csv")
    assert [(r["scenario"], r["noise"]) for r in res] == [("my_map", "0.5"), ("my_map", "0.0")]
    cfg = yaml.safe_load((out / "config.yaml").read_text())
    assert cfg["scenarios_given"] == {"my_map": {"from": npy, "start": [3, 5, 0], "task": ["M8", "M10"]}}
    assert f"scenario {npy}" in cfg["inputs_sha256"]
    # setting 0 (λ = 0.5) draws the keys `hapjax explore` draws: the same trials
    ex = tmp_path / "ex"
    rc, err = cli(["explore", "--scenario", npy, "--start", "3,5,0", "--task", "8,10", "--trials", "4",
                   "--noise", "0.5", "--max-touches", "8", "--quiet", "--out", str(ex)], capsys)
    assert rc == 0, err
    got = rows(out / "trials" / "setting_0000.csv")
    want = rows(ex / "trials.csv")
    assert [int(g["l"]) for g in got] == [int(w["l"]) for w in want]
    assert [float(g["gamma"]) for g in got] == pytest.approx([float(w["gamma"]) for w in want], rel=1e-5)
    # the same command resumes; another start is another sweep
    assert cli(argv, capsys)[0] == 0
    moved = [("3,4,0" if a == "3,5,0" else a) for a in argv]
    rc, err = cli(moved, capsys)
    assert rc == 2 and "different config" in err and err.count("\n") == 1


BAD_CLI = {
    "no --start": (["--task", "M8,M10"], "a .npy map needs a start voxel (--start x,y,z"),
    "no --task": (["--start", "3,5,0"], "a .npy map needs its task materials (--task"),
    "short start": (["--start", "3,5", "--task", "M8,M10"], "start='3,5' must be three integers"),
    "off the grid": (["--start", "8,5,0", "--task", "M8,M10"], "off the grid"),
    "unknown task": (["--start", "3,5,0", "--task", "M8,M99"], "task material 'M99' is not in the material table"),
    "one task": (["--start", "3,5,0", "--task", "M8"], "must name two materials"),
    "same task": (["--start", "3,5,0", "--task", "8,M8"], "must differ"),
    "no benchmark": (["--start", "3,5,0", "--task", "M2,M3"], "no benchmark voxels"),
}


@pytest.mark.parametrize("case", list(BAD_CLI))
def test_cli_sweep_bad_user_map(case, npy, tmp_path, capsys):
    extra, needle = BAD_CLI[case]
    out = tmp_path / "o"
    rc, err = cli(["sweep", "--study", "explore", "--scenario", npy, *extra, "--out", str(out), *RUN], capsys)
    assert_one_line(rc, err, needle, out)


@pytest.mark.parametrize("argv,needle", [
    (["--study", "explore", "--start", "3,5,0"], "--start and --task need --scenario"),
    (["--study", "confusion", "--scenario", "I", "--start", "3,5,0"], "takes no scenario"),
])
def test_cli_sweep_start_task_misplaced(argv, needle, tmp_path, capsys):
    out = tmp_path / "o"
    rc, err = cli(["sweep", *argv, "--trials", "2", "--quiet", "--out", str(out)], capsys)
    assert_one_line(rc, err, needle, out)


def study_doc(npy, shape_file, out):
    return {"out": str(out), "trials": 2, "studies": {"mine": {
        "study": "explore",
        "scenarios": [{"scenario": npy, "start": [3, 5, 0], "task": ["M8", "M10"]},
                      {"scenario": npy, "start": "3,4,0", "task": [8, 10], "name": "low"},
                      {"scenario": shape_file, "task": "silicone,wood"}],
        "settings": {"max_touches": 8}}}}


def test_npy_map_and_shape_file_sweep_from_a_study_file(npy, tmp_path, capsys):
    shape = tmp_path / "half.yaml"
    shape.write_text("name: half\nshape: [8, 10, 1]\ntask: [M8, M10]\nstart: [4, 4, 0]\n"
                     "background: wood\nregions:\n  - material: silicone\n    halfspace: {axis: y, below: 5}\n")
    f = tmp_path / "s.yaml"
    out = tmp_path / "st"
    f.write_text(yaml.safe_dump(study_doc(npy, str(shape), out)))
    rc, err = cli(["study", str(f), "--quiet"], capsys)
    assert rc == 0, err
    res = rows(out / "mine" / "results.csv")
    assert [r["scenario"] for r in res] == ["my_map", "low", "half"]
    cfg = yaml.safe_load((out / "mine" / "config.yaml").read_text())
    assert cfg["scenarios_given"]["low"] == {"from": npy, "start": [3, 4, 0], "task": ["M8", "M10"]}
    assert cfg["scenarios_given"]["half"]["start"] == [4, 4, 0]


@pytest.mark.parametrize("entry,needle", [
    ({"scenario": "NPY", "task": ["M8", "M10"]}, "start: in a study's scenario entry"),
    ({"scenario": "NPY", "start": [3, 5, 0], "task": ["M8", "M10"], "stat": 1}, "unknown key 'stat'"),
    ({"scenario": "NPY", "start": [3, 5, 0], "task": ["M8", "granite"]}, "'granite'"),
    ({"scenario": "NPY", "start": [3, 5], "task": ["M8", "M10"]}, "must be three integers"),
])
def test_study_bad_scenario_entry_one_line(entry, needle, npy, tmp_path, capsys):
    entry = {k: (npy if v == "NPY" else v) for k, v in entry.items()}
    out = tmp_path / "st"
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump({"out": str(out), "trials": 2, "studies": {
        "a": {"study": "explore", "scenarios": ["I"]},
        "b": {"study": "explore", "scenarios": [entry]}}}))
    rc, err = cli(["study", str(f), "--quiet"], capsys)
    assert_one_line(rc, err, needle, out)
    assert "studies.b" in err


def test_run_sweep_with_a_scenario_object(tmp_path):
    sc = make_scenario(one_based() - 1, (3, 5, 0), ("M8", "M10"), name="obj")
    out = run_sweep(make_spec("explore", 2, [("max_touches", 8)], scenarios=[sc]), tmp_path / "o", quiet=True)
    res = rows(out / "results.csv")
    assert [r["scenario"] for r in res] == ["obj"] and all(1 <= float(r["l_mean"]) <= 8 for r in res)
