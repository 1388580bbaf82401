"""Scenarios: the built-in maps, the benchmark path B and Γ, and user scenarios through the CLI."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
import reference as R

from hapjax.io import cli
from hapjax.model.scenarios import benchmark_mask, builtin_scenarios, load_scenario, make_scenario

GOLDEN_PATH = Path("/work/shared/golden.json")
GOLDEN = json.loads(GOLDEN_PATH.read_text()) if GOLDEN_PATH.exists() else None
needs_golden = pytest.mark.skipif(GOLDEN is None, reason="/work/shared/golden.json not available")

SILICONE, WOOD = 7, 9
STARTS = {"I": (28, 30, 0), "II": (28, 31, 0), "III": (17, 35, 0)}


def spec_map(name):
    """The SPEC's conditions, written out: silicone (M8) where they hold, wood (M10) elsewhere."""
    x, y, _ = np.meshgrid(np.arange(30), np.arange(60), np.arange(1), indexing="ij")
    cond = {"I": y < 30,
            "II": y < 31 + np.round(20 * (1 - ((x - 14) / 14) ** 2)),
            "III": (x - 17) ** 2 + (y - 27) ** 2 <= 64}[name]
    return np.where(cond, SILICONE, WOOD)


@pytest.fixture(scope="module")
def scenarios():
    return builtin_scenarios()


# ---------------------------------------------------------------- built-in scenarios
@pytest.mark.parametrize("name", ["I", "II", "III"])
def test_builtin_matches_spec(scenarios, name):
    sc = scenarios[name]
    assert sc.shape == (30, 60, 1)
    np.testing.assert_array_equal(np.asarray(sc.materials), spec_map(name))
    assert tuple(int(s) for s in sc.start) == STARTS[name]
    assert tuple(int(t) for t in sc.task) == (SILICONE, WOOD)


@pytest.mark.parametrize("name", ["I", "II", "III"])
def test_benchmark_and_distance_vs_reference(scenarios, name):
    sc = scenarios[name]
    m = np.asarray(sc.materials)
    bench = R.benchmark(m, SILICONE, WOOD)
    np.testing.assert_array_equal(np.asarray(sc.benchmark), bench)
    assert int(sc.n_benchmark) == bench.sum()
    np.testing.assert_allclose(np.asarray(sc.dist_benchmark), R.dist_to_benchmark(bench), rtol=1e-6, atol=1e-6)
    assert bench[STARTS[name]], "the start voxel lies on the benchmark path"


@needs_golden
@pytest.mark.parametrize("name", ["I", "II", "III"])
def test_builtin_golden(scenarios, name):
    g = GOLDEN["scenarios"][name]
    sc = scenarios[name]
    m = np.asarray(sc.materials)
    assert int((m == SILICONE).sum()) == g["silicone_voxels"]
    assert int(sc.n_benchmark) == g["benchmark_voxels"]
    assert bool(np.asarray(sc.benchmark)[STARTS[name]]) == g["start_in_benchmark"]
    path = np.asarray(g["example_path"])
    # Γ = Σ_i dist_benchmark[v_i], from hapjax's distance map and from the reference
    dist = np.asarray(sc.dist_benchmark)
    got = float(np.sum(dist[path[:, 0], path[:, 1], path[:, 2]]))
    assert got == pytest.approx(g["gamma_of_example_path"], rel=1e-5)
    assert got / len(path) == pytest.approx(g["gamma_per_l"], rel=1e-5)
    ref, ref_l = R.gamma(path, R.benchmark(m, SILICONE, WOOD))
    assert ref == pytest.approx(g["gamma_of_example_path"], rel=1e-5)
    assert ref_l == pytest.approx(g["gamma_per_l"], rel=1e-5)


def test_benchmark_mask_random_maps():
    """B on random 3-D maps with other materials mixed in: hapjax vs the per-voxel reference."""
    rng = np.random.default_rng(0)
    for shape in [(5, 6, 4), (1, 7, 1), (3, 1, 5), (2, 2, 2)]:
        m = rng.choice([0, 3, SILICONE, WOOD], size=shape, p=[0.2, 0.1, 0.35, 0.35])
        np.testing.assert_array_equal(benchmark_mask(m, SILICONE, WOOD), R.benchmark(m, SILICONE, WOOD))


def test_make_scenario_rejects_in_python():
    from hapjax.errors import HapjaxError

    m = np.full((4, 4, 1), WOOD)
    with pytest.raises(HapjaxError, match="only one material"):
        make_scenario(m, (0, 0, 0), (SILICONE, WOOD))
    m[:2] = SILICONE
    with pytest.raises(HapjaxError, match="off the grid"):
        make_scenario(m, (4, 0, 0), (SILICONE, WOOD))
    with pytest.raises(HapjaxError, match="no benchmark"):
        make_scenario(m, (0, 0, 0), (0, 1))


# ---------------------------------------------------------------- user scenarios through the CLI
# Every good user scenario below has the same shape, name and run settings, so the CLI runs share
# one compiled kernel.
SHAPE = (8, 10, 1)
RUN = ["--trials", "2", "--chunk", "2", "--max-touches", "8", "--quiet"]


def user_map():
    """1-based material numbers: silicone (8) below y = 5, wood (10) above, a few others mixed in."""
    m = np.full(SHAPE, 10, np.int64)
    m[:, :5] = 8
    m[0, 9, 0] = 1
    m[7, 0, 0] = 3
    return m


def explore(args, tmp_path, capsys):
    out = tmp_path / "out"
    rc = cli.main(["explore", *args, "--out", str(out)])
    cap = capsys.readouterr()
    return rc, out, cap


def read_trials(out):
    with open(out / "trials.csv") as f:
        return list(csv.DictReader(f))


def test_cli_good_npy(tmp_path, capsys):
    p = tmp_path / "user.npy"
    np.save(p, user_map())
    rc, out, cap = explore(["--scenario", str(p), "--start", "3,5,0", "--task", "M8,M10", *RUN], tmp_path, capsys)
    assert rc == 0, cap.err
    rows = read_trials(out)
    assert [int(r["trial"]) for r in rows] == [0, 1]
    assert all(1 <= int(r["l"]) <= 8 for r in rows)
    assert all(float(r["gamma"]) >= 0 for r in rows)
    sc = load_scenario(str(p), start="3,5,0", task="M8,M10")
    np.testing.assert_array_equal(np.asarray(sc.materials), user_map() - 1)


YAMLS = {
    "halfspace": "    halfspace: {axis: y, below: 5}\n",
    "polynomial": "    polynomial: {axis: y, of: x, base: 3, center: 3.5, scale: 3.5, coeffs: [2, 0, -2]}\n",
    "sphere": "    sphere: {center: [4, 5, 0], radius: 3}\n",
}


def yaml_expected(kind):
    x, y, z = np.meshgrid(*(np.arange(s) for s in SHAPE), indexing="ij")
    cond = {"halfspace": y < 5,
            "polynomial": y < 3 + np.round(2 * (1 - ((x - 3.5) / 3.5) ** 2)),
            "sphere": (x - 4) ** 2 + (y - 5) ** 2 + z ** 2 <= 9}[kind]
    return np.where(cond, SILICONE, WOOD)


@pytest.mark.parametrize("kind", list(YAMLS))
def test_cli_yaml_shape_file(tmp_path, capsys, kind):
    p = tmp_path / f"{kind}.yaml"
    p.write_text(f"name: user\nshape: [{SHAPE[0]}, {SHAPE[1]}, {SHAPE[2]}]\ntask: [M8, M10]\n"
                 f"start: [4, 2, 0]\nbackground: wood\nregions:\n  - material: silicone\n" + YAMLS[kind])
    sc = load_scenario(str(p))
    np.testing.assert_array_equal(np.asarray(sc.materials), yaml_expected(kind))
    start = "4,4,0" if kind == "halfspace" else "4,2,0"   # on or next to each discontinuity
    rc, out, cap = explore(["--scenario", str(p), "--start", start, *RUN], tmp_path, capsys)
    assert rc == 0, cap.err
    rows = read_trials(out)
    assert len(rows) == 2 and all(r["scenario"] == "user" for r in rows)


def _npy(tmp_path, arr, name="bad.npy"):
    p = tmp_path / name
    np.save(p, arr)
    return str(p)


BAD = {
    "one material": lambda t: ["--scenario", _npy(t, np.full(SHAPE, 8)), "--start", "0,0,0", "--task", "M8,M10"],
    "start off the grid": lambda t: ["--scenario", _npy(t, user_map()), "--start", "8,0,0", "--task", "M8,M10"],
    "start negative": lambda t: ["--scenario", _npy(t, user_map()), "--start", "0,-1,0", "--task", "M8,M10"],
    "no benchmark voxels": lambda t: ["--scenario", _npy(t, user_map()), "--start", "0,0,0", "--task", "M2,M4"],
    "float dtype": lambda t: ["--scenario", _npy(t, user_map().astype(np.float64)), "--start", "0,0,0",
                              "--task", "M8,M10"],
    "value 0": lambda t: ["--scenario", _npy(t, np.where(user_map() == 3, 0, user_map())), "--start", "0,0,0",
                          "--task", "M8,M10"],
    "value 11": lambda t: ["--scenario", _npy(t, np.where(user_map() == 3, 11, user_map())), "--start", "0,0,0",
                           "--task", "M8,M10"],
    "missing --start": lambda t: ["--scenario", _npy(t, user_map()), "--task", "M8,M10"],
    "unknown scenario name": lambda t: ["--scenario", "IV"],
    "unknown task material": lambda t: ["--scenario", _npy(t, user_map()), "--start", "0,0,0", "--task", "M8,M99"],
}


@pytest.mark.parametrize("case", list(BAD))
def test_cli_bad_scenario(tmp_path, capsys, case):
    rc, out, cap = explore([*BAD[case](tmp_path), *RUN], tmp_path, capsys)
    assert rc == 2, (case, rc, cap.err)
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1, lines
    assert lines[0].startswith("hapjax: error:"), lines[0]
    assert "Traceback" not in cap.err
    assert not (out / "trials.csv").exists()
