"""Global sensitivity studies (SALib): the estimator wiring on known functions, and a small
Sobol' and Morris study end to end."""

import csv
import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from test_sweep import assert_same_files

from hapjax.errors import HapjaxError
from hapjax.io.cli import main
from hapjax.studies import sensitivity as gsa
from hapjax.studies.study_file import load_study, read_yaml
from hapjax.studies.sweep.design import read_design

REPO = Path(__file__).resolve().parents[1]
GLOBAL = REPO / "studies" / "global.yaml"
PI = math.pi
# Ishigami (a = 7, b = 0.1): analytic first-order and total indices of x1, x2, x3
ISHIGAMI_S1 = (0.3139, 0.4424, 0.0)
ISHIGAMI_ST = (0.5576, 0.4424, 0.2437)
ISHIGAMI_S13 = 0.2437


def ishigami(X):
    from SALib.test_functions import Ishigami

    return Ishigami.evaluate(X)


def fake_results(m, columns: dict) -> list[dict]:
    """results.csv rows (as csv.DictReader gives them) in the sweep's layout: scenario-major,
    then the sample's rows; `columns` maps scenario -> {results column: (rows,) values}."""
    out = []
    for sc, cols in columns.items():
        for i in range(m.n_rows):
            out.append({"scenario": sc, **{c: repr(float(v[i])) for c, v in cols.items()}})
    return out


def read_rows(path):
    return list(csv.DictReader(open(path)))


def by_key(rows, *cols):
    return {tuple(r[c] for c in cols): r for r in rows}


def test_sobol_wiring_on_ishigami(tmp_path):
    """Sample -> results rows -> responses -> indices.csv reproduces the analytic indices, and
    puts each scenario's and each parameter's numbers in its own row."""
    m = gsa.GlobalMethod(method="sobol", study="explore", names=("beta", "beta_I_a", "beta_S_b"),
                         bounds=((-PI, PI),) * 3, base_samples=1024,
                         metrics=("gamma_per_l", "l"), resamples=100, seed=3)
    X = gsa.sample(m)
    assert X.shape == (m.n_rows, 3) == (1024 * 8, 3)
    y = ishigami(X)
    y_perm = ishigami(X[:, [1, 2, 0]])      # scenario II: the roles of the parameters rotated
    rows = fake_results(m, {"I": {"gamma_per_l_mean": y, "l_mean": 2 * y + 1},
                            "II": {"gamma_per_l_mean": y_perm, "l_mean": y_perm}})
    Ys = gsa.responses(m, rows, ["I", "II"])
    idx, s2 = gsa.write_indices(m, X, Ys, tmp_path)
    got = by_key(read_rows(tmp_path / gsa.INDICES), "scenario", "output", "parameter")
    assert len(got) == 2 * 2 * 3 == len(idx)
    names = m.names
    expect = {"I": (ISHIGAMI_S1, ISHIGAMI_ST),
              "II": ((ISHIGAMI_S1[2], ISHIGAMI_S1[0], ISHIGAMI_S1[1]),
                     (ISHIGAMI_ST[2], ISHIGAMI_ST[0], ISHIGAMI_ST[1]))}
    for sc, (s1, st) in expect.items():
        for out in ("gamma_per_l", "l"):      # an affine map of the output keeps the indices
            for i, n in enumerate(names):
                r = got[(sc, out, n)]
                assert abs(float(r["S1"]) - s1[i]) < 0.05, (sc, out, n, r)
                assert abs(float(r["ST"]) - st[i]) < 0.05, (sc, out, n, r)
                assert 0 < float(r["S1_conf"]) < 0.1 and 0 < float(r["ST_conf"]) < 0.1
    s2got = by_key(read_rows(tmp_path / gsa.INDICES_S2), "scenario", "output", "parameter",
                   "parameter_2")
    assert len(s2got) == 2 * 2 * 3
    assert abs(float(s2got[("I", "gamma_per_l", "beta", "beta_S_b")]["S2"]) - ISHIGAMI_S13) < 0.1
    assert abs(float(s2got[("I", "gamma_per_l", "beta", "beta_I_a")]["S2"])) < 0.1
    # x1 x3 interact in II too, where they are parameters 2 and 1
    assert abs(float(s2got[("II", "l", "beta", "beta_I_a")]["S2"]) - ISHIGAMI_S13) < 0.1


def test_wrong_wiring_would_fail():
    """The checks above would catch permuted rows or swapped parameter columns."""
    m = gsa.GlobalMethod(method="sobol", study="explore", names=("beta", "beta_I_a", "beta_S_b"),
                         bounds=((-PI, PI),) * 3, base_samples=1024, metrics=("l",),
                         resamples=50, seed=3)
    X = gsa.sample(m)
    y = ishigami(X)
    shuffled = gsa.analyze(m, X, np.random.default_rng(0).permutation(y))
    assert abs(shuffled["S1"][1] - ISHIGAMI_S1[1]) > 0.2
    swapped = gsa.analyze(m, X, ishigami(X[:, [1, 0, 2]]))
    assert abs(swapped["S1"][0] - ISHIGAMI_S1[0]) > 0.1 and abs(swapped["ST"][2] - 0.2437) > 0.1 \
        or abs(swapped["S1"][1] - ISHIGAMI_S1[1]) > 0.1


def test_morris_wiring_on_a_linear_function(tmp_path):
    """y = 3 a − b + 0 c: elementary effects μ = (3, −1, 0) × range, μ* = |μ|, σ = 0."""
    m = gsa.GlobalMethod(method="morris", study="explore", names=("beta_I_a", "beta_I_b", "beta_S_a"),
                         bounds=((0.5, 1.5), (1.0, 3.0), (2.0, 4.0)), base_samples=20,
                         metrics=("gamma_per_l",), levels=4, resamples=100, seed=1)
    X = gsa.sample(m)
    assert X.shape == (20 * 4, 3)
    y = 3 * X[:, 0] - X[:, 1] + 0 * X[:, 2] + 5
    rows = fake_results(m, {"I": {"gamma_per_l_mean": y}})
    gsa.write_indices(m, X, gsa.responses(m, rows, ["I"]), tmp_path)
    got = {r["parameter"]: r for r in read_rows(tmp_path / gsa.INDICES)}
    assert list(read_rows(tmp_path / gsa.INDICES)[0]) == ["scenario", "output", "parameter",
                                                          "mu", "mu_star", "mu_star_conf", "sigma"]
    for n, mu in (("beta_I_a", 3 * 1.0), ("beta_I_b", -1 * 2.0), ("beta_S_a", 0.0)):
        assert math.isclose(float(got[n]["mu"]), mu, abs_tol=1e-6), (n, got[n])
        assert math.isclose(float(got[n]["mu_star"]), abs(mu), abs_tol=1e-6)
        assert abs(float(got[n]["sigma"])) < 1e-6
    assert not (tmp_path / gsa.INDICES_S2).exists()


def test_constant_output_has_empty_indices(tmp_path):
    m = gsa.GlobalMethod(method="sobol", study="explore", names=("beta", "alpha"),
                         bounds=((2.0, 4.0), (1.0, 2.0)), base_samples=8, metrics=("covered",),
                         resamples=20)
    X = gsa.sample(m)
    rows = fake_results(m, {"I": {"covered_rate": np.ones(len(X))}})
    gsa.write_indices(m, X, gsa.responses(m, rows, ["I"]), tmp_path)
    r = read_rows(tmp_path / gsa.INDICES)
    assert len(r) == 2 and all(x["S1"] == "" and x["ST_conf"] == "" for x in r)
    with pytest.raises(HapjaxError, match="results hold 15 settings"):
        gsa.responses(m, rows[:15], ["I"])
    with pytest.raises(HapjaxError, match="not all scenario II"):
        gsa.responses(m, rows + rows, ["I", "II"])


# ------------------------------------------------------------------ study files

SMALL = """\
trials: 2
chunk: 4
scenarios: [I, III]
studies:
  sobol:
    study: explore
    method: sobol
    base_samples: 4
    parameters: {beta_I_a: [0.5, 2.0], beta_S_b: [0.5, 2.0]}
    settings: {max_touches: 12, fill: nearest}
    resamples: 50
    outputs: [results, plot]
  morris:
    study: explore
    method: morris
    base_samples: 3
    levels: 4
    parameters: {beta: [4.5, 18.0], beta_I_a: [0.5, 2.0]}
    settings: {max_touches: 12}
    metrics: [gamma_per_l]
    resamples: 50
    outputs: [results]
"""


def test_small_sobol_and_morris_studies_end_to_end(tmp_path):
    y = tmp_path / "g.yaml"
    y.write_text(SMALL)
    a, b = tmp_path / "a", tmp_path / "b"
    assert main(["study", str(y), "--out", str(a), "--quiet"]) == 0
    sob, mor = a / "sobol", a / "morris"
    # the sample matrix is the design, the sweep ran it once per scenario
    st = load_study(y).subs[0]
    names, rows = read_design(sob / "design.csv", "explore")
    assert names == ["beta_I_a", "beta_S_b", "max_touches", "fill"]
    X = gsa.sample(st.method)
    assert np.array_equal(np.array([r[:2] for r in rows]), X) and len(rows) == 4 * 6
    res = read_rows(sob / "results.csv")
    assert len(res) == 2 * 24 and [r["scenario"] for r in res[::24]] == ["I", "III"]
    assert float(res[1]["beta_I_a"]) == pytest.approx(X[1, 0], rel=1e-9)
    idx = read_rows(sob / "indices.csv")
    assert list(idx[0]) == ["scenario", "output", "parameter", "S1", "S1_conf", "ST", "ST_conf"]
    assert {(r["scenario"], r["output"], r["parameter"]) for r in idx} == {
        (s, o, p) for s in ("I", "III") for o in ("gamma_per_l", "l", "covered")
        for p in ("beta_I_a", "beta_S_b")}
    s2 = read_rows(sob / "indices_s2.csv")
    assert len(s2) == 2 * 3 and list(s2[0])[3:] == ["parameter_2", "S2", "S2_conf"]
    assert (sob / "indices.png").exists() and not (sob / "trials").exists()
    cfg = yaml.safe_load((sob / "config.yaml").read_text())
    assert cfg["method"]["sample_seed"] == 0 and cfg["method"]["rows"] == 24
    assert cfg["design"]["rows"] == 24
    mi = read_rows(mor / "indices.csv")
    assert len(mi) == 2 * 1 * 2 and len(read_rows(mor / "design.csv")) == 3 * 3
    assert not (mor / "indices.png").exists()
    # seeded sampling and bootstrap: a second run is byte-identical; rerunning resumes
    assert main(["study", str(y), "--out", str(b), "--quiet"]) == 0
    assert_same_files(a / "sobol", b / "sobol")
    assert_same_files(a / "morris", b / "morris")
    assert main(["study", str(y), "--out", str(a), "--quiet"]) == 0
    assert_same_files(a / "sobol", b / "sobol")


DROP = object()


@pytest.mark.parametrize("edit,needle", [
    ({"method": "fast"}, "method='fast' is not a method (allowed: sobol, morris)"),
    ({"base_samples": 6}, "base_samples=6 must be a power of 2"),
    ({"base_samples": "x"}, "base_samples='x' is not an integer"),
    ({"base_samples": DROP}, "missing key 'base_samples'"),
    ({"parameters": {"beta": [4.5, 18]}}, "at least two parameters"),
    ({"parameters": {"beta": [18, 4.5], "alpha": [1, 2]}}, "low must be below high"),
    ({"parameters": {"beta": [0.5, 18], "alpha": [1, 2]}}, "beta=0.5 is out of range"),
    ({"parameters": {"fill": [0, 1], "alpha": [1, 2]}}, "only traced real parameters"),
    ({"parameters": {"nosuch": [0, 1], "alpha": [1, 2]}}, "unknown parameter 'nosuch'"),
    ({"parameters": {"beta": 9, "alpha": [1, 2]}}, "must be [low, high]"),
    ({"metrics": ["rate"]}, "'rate' is not an output of the explore study"),
    ({"settings": {"beta_I_a": 1.0}}, "varied by the method"),
    ({"settings": {"fill": ["nearest", "prior"]}}, "give one value"),
    ({"levels": 4}, "levels applies to morris only"),
    ({"confidence": 1.5}, "confidence=1.5 is out of range"),
    ({"design": "x.csv"}, "'design' and 'method' exclude each other"),
    ({"method": DROP}, "needs 'method' (sobol, morris or cmaes)"),
])
def test_bad_method_keys_exit_2_one_line_nothing_written(edit, needle, tmp_path, capsys):
    doc = yaml.safe_load(SMALL)
    sub = doc["studies"]["sobol"]
    for k, v in edit.items():
        if v is DROP:
            sub.pop(k)
        else:
            sub[k] = v
    y = tmp_path / "g.yaml"
    y.write_text(yaml.safe_dump(doc))
    rc = main(["study", str(y), "--out", str(tmp_path / "o"), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and needle in err, err
    assert err.count("\n") == 1 and not (tmp_path / "o").exists()


def test_shipped_global_study_is_the_documented_one(tmp_path):
    st = load_study(GLOBAL)
    (sub,) = st.subs
    m = sub.method
    assert m.method == "sobol" and m.second_order and st.out == "results/studies/global"
    defaults = {"beta": 9.0, "beta_I_a": 1.0, "beta_I_b": 2.5, "beta_U_a": 4.0, "beta_U_b": 1.0,
                "beta_S_a": 3.0, "beta_S_b": 1.0}
    bounds = dict(zip(m.names, m.bounds))
    assert bounds.pop("alpha") == (1.005, 1.02)              # α − 1 scaled: 0.01 × (0.5, 2)
    assert bounds == {n: (0.5 * d, 2 * d) for n, d in defaults.items()}
    assert sub.spec.scenarios == ("I", "II", "III") and "trials" not in sub.spec.outputs
    assert m.metrics == ("gamma_per_l", "l", "covered")
    assert len(sub.spec.design[1]) == m.n_rows == 18 * m.base_samples
    assert read_yaml(GLOBAL)["studies"]["sobol"]["settings"] == {"fill": "nearest"}
