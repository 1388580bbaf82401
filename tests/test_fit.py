"""Table II fits (`method: cmaes`, hapjax.studies.fit) and parameter files (hapjax.studies.params_file)."""

import csv
import json
import math
from pathlib import Path

import pytest
import yaml

from hapjax.errors import HapjaxError
from hapjax.io.cli import main
from hapjax.studies import fit, params_file
from hapjax.studies.simulate import PAPER_MEANS, PAPER_STDS
from hapjax.studies.study_file import load_study, parse_study

REPO = Path(__file__).resolve().parents[1]
OPT = {"beta_S_b": 2.0, "beta_U_a": 3.0}        # where the fake model meets Table II exactly


def outputs(d: Path) -> dict:
    return {p.relative_to(d).as_posix(): p.read_bytes() for p in sorted(d.rglob("*"))
            if p.is_file() and p.name != "provenance.json" and ".chunks" not in p.parts}


class FakeModel:
    """A model whose six means equal the paper's at OPT: l ∝ (β_S b / 2)^0.7, Γ/l ∝ (β_U a / 3)^0.5."""

    def __init__(self, fail_at=None):
        self.calls, self.fail_at = [], fail_at

    def means(self, row):
        return {sc: {"l": PAPER_MEANS[sc]["l"] * (row["beta_S_b"] / OPT["beta_S_b"]) ** 0.7,
                     "gamma_per_l": PAPER_MEANS[sc]["gamma_per_l"] * (row["beta_U_a"] / OPT["beta_U_a"]) ** 0.5,
                     "gamma": PAPER_MEANS[sc]["gamma"], "covered": 1.0} for sc in ("I", "II", "III")}

    def generation(self, folder, g, rows):
        if g == self.fail_at:
            raise KeyboardInterrupt
        self.calls.append(len(rows))
        return [self.means(r) for r in rows]

    def validate(self, folder, row):
        out = []
        for sc, mm in self.means(row).items():
            r = {"scenario": sc, "trials": "1000", "covered_rate": "1.0"}
            for q in ("l", "gamma_per_l", "gamma"):
                r.update({f"{q}_mean": repr(mm[q]), f"{q}_std": "0.1", f"{q}_lo": "0", f"{q}_hi": "1"})
            out.append(r)
        return out


def method(**kw):
    sub = {"study": "explore", "method": "cmaes", "population": 8, "generations": 40, "trials": 10,
           "parameters": {"beta_S_b": [0.1, 10.0], "beta_U_a": [0.4, 40.0]},
           "settings": {"reading": "nearest"}}
    sub.update(kw)
    return fit.parse_method(sub, {"seed": 3})


# ------------------------------------------------------------------ the objective

def test_objective_is_table2_in_its_standard_errors():
    t = fit.paper_targets(["I", "II", "III"])
    assert t["I"]["l"] == (31.2, pytest.approx(4.5 / math.sqrt(10)))
    assert t["II"]["gamma_per_l"][1] == pytest.approx(0.05 / math.sqrt(10))    # printed σ 0.0, floored
    assert PAPER_STDS["II"]["gamma_per_l"] == 0.0
    paper = {sc: dict(PAPER_MEANS[sc]) for sc in t}
    assert fit.objective(paper, t) == 0.0
    paper["III"]["l"] += 2 * t["III"]["l"][1]                                  # two standard errors off
    assert fit.objective(paper, t) == pytest.approx(4.0)
    with pytest.raises(HapjaxError, match="paper's scenarios"):
        fit.paper_targets(["I", "my.yaml"])


def test_scales_round_trip_and_start_at_the_paper():
    m = method(parameters={"alpha": [1.001, 1.1], "beta_S_b": [0.1, 10.0], "stop_coverage": [0.5, 1.0]})
    u = m.x0()
    assert u[0] == pytest.approx(0.5) and u[1] == pytest.approx(0.5)      # α − 1 = 0.01, b = 1: log-box centres
    assert u[2] == pytest.approx(0.9)                                      # 0.95, linear
    v = m.decode(u)
    assert v == {"alpha": 1.01, "beta_S_b": 1.0, "stop_coverage": 0.95}
    assert m.decode([0.0, 1.0, 1.0]) == {"alpha": 1.001, "beta_S_b": 10.0, "stop_coverage": 1.0}


# ------------------------------------------------------------------ CMA-ES on a known optimum

def test_cmaes_finds_a_known_optimum_one_batch_a_generation(tmp_path):
    m = method()
    fake = FakeModel()
    res = fit.run_fit(m, tmp_path / "a", evaluator=fake)
    assert fake.calls and set(fake.calls) == {8}                          # each population one call
    assert res["best"]["beta_S_b"] == pytest.approx(OPT["beta_S_b"], rel=0.02)
    assert res["best"]["beta_U_a"] == pytest.approx(OPT["beta_U_a"], rel=0.02)
    assert res["objective"] < 0.05
    assert res["best_per_generation"][-1] < res["best_per_generation"][0]
    best = params_file.load_params(tmp_path / "a" / "best.yaml")          # a parameter file
    assert best["beta_S_b"] == res["best"]["beta_S_b"] and best["reading"] == "nearest"
    hist = list(csv.DictReader(open(tmp_path / "a" / "history.csv")))
    assert len(hist) == 8 * res["generations"]
    assert min(float(r["objective"]) for r in hist) == res["objective"]
    val = list(csv.DictReader(open(tmp_path / "a" / "validation.csv")))
    assert [r["quantity"] for r in val[:3]] == ["l", "gamma_per_l", "gamma"]
    assert abs(float(val[0]["z"])) < 1


def test_same_seed_same_bytes_and_resume_after_kill(tmp_path):
    m = method(generations=6)
    fit.run_fit(m, tmp_path / "a", evaluator=FakeModel())
    fit.run_fit(m, tmp_path / "b", evaluator=FakeModel())
    assert outputs(tmp_path / "a") == outputs(tmp_path / "b")
    with pytest.raises(KeyboardInterrupt):                                # killed in generation 3
        fit.run_fit(m, tmp_path / "c", evaluator=FakeModel(fail_at=3))
    assert {r["generation"] for r in csv.DictReader(open(tmp_path / "c" / "history.csv"))} == {"0", "1", "2"}
    again = FakeModel()
    fit.run_fit(m, tmp_path / "c", evaluator=again)
    assert again.calls == [8, 8, 8]                                        # generations 3-5 only
    assert outputs(tmp_path / "c") == outputs(tmp_path / "a")
    other = fit.parse_method({"study": "explore", "method": "cmaes", "population": 8, "generations": 6,
                              "trials": 10, "parameters": {"beta_S_b": [0.1, 10.0], "beta_U_a": [0.4, 40.0]}},
                             {"seed": 4})                                  # another seed, another fit
    fit.run_fit(other, tmp_path / "d", evaluator=FakeModel())
    assert outputs(tmp_path / "d")["history.csv"] != outputs(tmp_path / "a")["history.csv"]


class FlatModel(FakeModel):
    """FakeModel on parameters rounded to one significant digit: flat steps, as common random
    numbers make the real objective, on which pycma stops a run ('tolflatfitness')."""

    def means(self, row):
        return super().means({k: float(f"{v:.1g}") for k, v in row.items() if k in OPT})


def test_restarts_double_the_population_and_resume_to_the_same_bytes(tmp_path):
    m = method(generations=30, restarts=2)
    fake = FlatModel()
    res = fit.run_fit(m, tmp_path / "a", evaluator=fake)
    runs = res["runs"]
    assert [r["population"] for r in runs] == [8, 16, 32][:len(runs)] and len(runs) >= 2
    assert all("tolflatfitness" in r["stop"] for r in runs[:-1])          # pycma stopped each earlier run
    assert fake.calls == sum(([r["population"]] * r["generations"] for r in runs), [])
    assert [r["start_generation"] for r in runs[1:]] == [sum(r["generations"] for r in runs[:i + 1])
                                                          for i in range(len(runs) - 1)]
    hist = list(csv.DictReader(open(tmp_path / "a" / "history.csv")))
    assert len(hist) == sum(fake.calls)
    kill = runs[1]["start_generation"] + 1                                # killed in the second run
    with pytest.raises(KeyboardInterrupt):
        fit.run_fit(m, tmp_path / "b", evaluator=FlatModel(fail_at=kill))
    again = FlatModel()
    fit.run_fit(m, tmp_path / "b", evaluator=again)
    assert again.calls == fake.calls[kill:]
    assert outputs(tmp_path / "b") == outputs(tmp_path / "a")
    from hapjax.io.plots.fit import restarts_of

    assert restarts_of(hist) == [r["start_generation"] for r in runs[1:]]    # the figure's restart lines
    one = method(generations=30)                                          # no restarts: pycma's stop ends it
    res1 = fit.run_fit(one, tmp_path / "c", evaluator=FlatModel())
    assert len(res1["runs"]) == 1 and res1["generations"] == runs[0]["generations"]
    assert "restarts" not in one.config() and m.config()["restarts"] == 2
    with pytest.raises(HapjaxError, match="restarts"):
        method(restarts=-1)


# ------------------------------------------------------------------ a short real fit

TINY = """
name: tiny
seed: 0
trials: 2
chunk: 4
scenarios: [I, II, III]
studies:
  nearest:
    study: explore
    method: cmaes
    population: 2
    generations: 2
    validation_trials: 4              # 1 × 4 items: the generations' chunk shape, no new compile
    parameters:
      beta_S_b: [0.1, 10.0]
      stop_coverage: [0.5, 1.0]
    settings: {reading: nearest, max_touches: 12}
"""


def test_short_real_fit_runs_resumes_and_its_best_is_a_parameter_file(tmp_path, capsys):
    src = tmp_path / "tiny.yaml"
    src.write_text(TINY)
    out = tmp_path / "out"
    assert main(["study", str(src), "--out", str(out), "--quiet"]) == 0
    sub = out / "nearest"
    for f in ("history.csv", "best.yaml", "validation.csv", "region.png", "convergence.png",
              "generation_000/results.csv", "generation_001/results.csv", "validation/results.csv"):
        assert (sub / f).exists(), f
    for f in ("region_I.png", "region_II.png", "region_III.png", "convergence.png"):
        assert (out / f).exists(), f
    hist = list(csv.DictReader(open(sub / "history.csv")))
    assert len(hist) == 4 and all(float(r["I_l"]) <= 12 for r in hist)
    gen0 = list(csv.DictReader(open(sub / "generation_000" / "results.csv")))
    assert len(gen0) == 3 * 2                                              # 3 scenarios × the population
    assert gen0[0]["l_mean"] == hist[0]["I_l"] and gen0[2]["l_mean"] == hist[0]["II_l"]
    prov = json.loads((sub / "provenance.json").read_text())
    assert prov["fit_touches"] == sum(round(float(r["l_mean"]) * 2) for r in gen0) + sum(
        round(float(r["l_mean"]) * 2) for r in csv.DictReader(open(sub / "generation_001" / "results.csv")))
    assert prov["fit_touches_per_s"] > 0
    first = outputs(out)

    # killed in generation 1: its history rows, one chunk and its outputs never written
    lines = (sub / "history.csv").read_text().splitlines(keepends=True)
    (sub / "history.csv").write_text("".join(lines[:3]))
    g1 = sub / "generation_001"
    man = json.loads((g1 / ".chunks" / "manifest.json").read_text())
    man["done"] = man["done"][1:]
    (g1 / ".chunks" / "manifest.json").write_text(json.dumps(man))
    (g1 / ".chunks" / "chunk_000000.npy").unlink()
    for f in ("results.csv", "provenance.json"):
        (g1 / f).unlink()
    for f in ("best.yaml", "validation.csv"):
        (sub / f).unlink()
    assert main(["study", str(src), "--out", str(out), "--quiet"]) == 0
    assert outputs(out) == first

    # simulate(params=best.yaml) runs the best configuration: the sweep's trials (common random
    # numbers, seed 0), so the generation's mean l
    import numpy as np

    from hapjax.studies.simulate import simulate

    best = fit.best_of(hist)
    g, k = int(best["generation"]), int(best["member"])
    res = list(csv.DictReader(open(sub / f"generation_{g:03d}" / "results.csv")))
    run = simulate("I", 4, params=str(sub / "best.yaml"), chunk=4)
    assert run.config.reading == "nearest" and float(run.params.beta_S_b) == float(best["beta_S_b"])
    assert float(np.mean(run.l[:2])) == pytest.approx(float(res[k]["l_mean"]))


def test_explore_takes_params_and_set(tmp_path):
    p = tmp_path / "best.yaml"
    p.write_text(params_file.dump_params({"reading": "prior", "beta_S_b": 2.5, "max_touches": 30, "u_sigma": 2.0}))
    assert main(["explore", "--scenario", "I", "--trials", "4", "--params", str(p), "--set", "beta_U_a=3.5",
                 "--max-touches", "40", "--fill", "nearest", "--out", str(tmp_path / "e"), "--quiet"]) == 0
    summ = json.loads((tmp_path / "e" / "summary.json").read_text())
    assert summ["params"]["beta_S_b"] == 2.5 and summ["params"]["beta_U_a"] == 3.5     # file, then --set
    assert summ["max_touches"] == 40 and summ["reading"] == "nearest"                    # flags win
    assert summ["u_sigma"] == 2.0 and summ["params_file"] == str(p)


# ------------------------------------------------------------------ parameter files

def test_params_file_round_trip_and_layers(tmp_path):
    vals = {"reading": "examples/my_reading.py:knn3", "beta_S_b": 2.0, "max_touches": 40, "alpha": 1.0123}
    p = tmp_path / "p.yaml"
    p.write_text(params_file.dump_params(vals, "a comment\nsecond line"))
    assert params_file.load_params(p) == vals
    assert params_file.merge({"fill": "prior", "beta": 3.0}, {"reading": "nearest"}) == {"beta": 3.0, "reading": "nearest"}
    ep = params_file.explore_params(vals)
    assert ep.beta_S_b == 2.0 and ep.max_touches == 40 and ep.beta == 9.0
    sets, design = params_file.sweep_inputs({"beta": 3.0, "reading": "nearest-decay"}, [("fill", "nearest,prior")],
                                            None, "explore")
    assert sets == [("fill", "nearest,prior"), ("beta", [3.0])] and design is None
    _, d = params_file.sweep_inputs({"beta": 3.0, "u_sigma": 2.0}, [], {"u_sigma": [0.5, 1.0]}, "explore")
    assert d == (["u_sigma", "beta"], [(0.5, 3.0), (1.0, 3.0)])
    study = parse_study({"studies": {"s": {"study": "explore", "trials": 2, "settings": {"beta": [4.0, 5.0]}}}},
                        "x", params=p)
    assert dict(study.subs[0].spec.axes)["beta_S_b"] == (2.0,) and dict(study.subs[0].spec.axes)["beta"] == (4.0, 5.0)


@pytest.mark.parametrize("text, needle", [
    ("beta_Q: 2\n", "unknown parameter 'beta_Q'"),
    ("beta_S_b: -1\n", "beta_S_b=-1 is out of range"),
    ("beta_S_b: abc\n", "is not a number"),
    ("reading: no-such\n", "reading='no-such' is not allowed"),
    ("samples: 3\n", "does not apply to the explore study"),
    ("- 1\n- 2\n", "must be a mapping"),
    ("a: [1\n", "unreadable YAML"),
])
def test_bad_params_file_one_line_exit_2(tmp_path, capsys, text, needle):
    p = tmp_path / "p.yaml"
    p.write_text(text)
    for argv in (["explore", "--scenario", "I", "--params", str(p), "--out", str(tmp_path / "o")],
                 ["sweep", "--study", "explore", "--trials", "2", "--params", str(p), "--out", str(tmp_path / "s")],
                 ["study", str(REPO / "studies" / "noise.yaml"), "--params", str(p), "--out", str(tmp_path / "t")]):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert needle in err and err.count("\n") == 1 and "p.yaml" in err, (argv[0], err)
    assert not (tmp_path / "o").exists() and not (tmp_path / "s").exists() and not (tmp_path / "t").exists()


def test_missing_params_file_and_bad_set(tmp_path, capsys):
    for argv, needle in (
            (["explore", "--scenario", "I", "--params", str(tmp_path / "none.yaml"), "--out", str(tmp_path / "o")],
             "cannot be read"),
            (["sweep", "--study", "explore", "--trials", "2", "--params", str(tmp_path / "none.yaml"),
              "--out", str(tmp_path / "o")], "cannot be read"),
            (["explore", "--scenario", "I", "--set", "beta_S_b", "--out", str(tmp_path / "o")], "NAME=VALUE"),
            (["explore", "--scenario", "I", "--set", "beta_S_b=0", "--out", str(tmp_path / "o")], "out of range"),
            (["explore", "--scenario", "I", "--set", "nope=1", "--out", str(tmp_path / "o")], "unknown parameter")):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert needle in err and err.count("\n") == 1, err
    assert not (tmp_path / "o").exists()


# ------------------------------------------------------------------ the study file's fit keys

@pytest.mark.parametrize("change, needle", [
    ({"population": None}, "missing key 'population'"),
    ({"parameters": {"beta_Q": [1, 2]}}, "unknown parameter 'beta_Q'"),
    ({"parameters": {"beta_S_b": [2, 1]}}, "low < high"),
    ({"parameters": {"max_touches": [10, 20]}}, "only traced real parameters"),
    ({"streams": "independent"}, "common random numbers"),
    ({"scenarios": ["I", "x.yaml"]}, "paper's scenarios"),
    ({"sigma0": 2}, "sigma0=2"),
    ({"validation_seed": 0}, "fresh trials"),
    ({"settings": {"beta_S_b": 1.0}}, "is fitted"),
    ({"levels": 4}, "unknown key 'levels'"),
])
def test_bad_fit_sub_study(tmp_path, capsys, change, needle):
    sub = {"study": "explore", "method": "cmaes", "population": 4, "generations": 2, "trials": 2,
           "parameters": {"beta_S_b": [0.1, 10.0], "beta_U_a": [0.4, 40.0]}}
    sub.update(change)
    sub = {k: v for k, v in sub.items() if v is not None}
    src = tmp_path / "f.yaml"
    src.write_text(yaml.safe_dump({"seed": 0, "studies": {"fit": sub}}))
    assert main(["study", str(src), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert needle in err and err.count("\n") == 1 and "studies.fit" in err, err
    assert not (tmp_path / "o").exists()


def test_shipped_fit_file_validates():
    study = load_study(REPO / "studies" / "table2_fit.yaml")
    readings = {dict(s.method.fixed)["reading"] for s in study.subs}
    assert {"nearest", "nearest-face", "nearest-decay", "decay-omega", "examples/my_reading.py:knn3"} <= readings
    for s in study.subs:
        assert s.method.validation_trials == 1000 and len(s.method.names) >= 8
    # the restarts experiment: table2_fit's nearest-face fit on seeds 0 and 1, with restarts
    face = next(s.method for s in study.subs if s.name == "nearest-face")
    runs = load_study(REPO / "studies" / "fit_restarts.yaml").subs
    assert [s.method.seed for s in runs] == [0, 1] and all(s.method.restarts == 2 for s in runs)
    same = ("names", "bounds", "fixed", "scenarios", "trials", "population", "sigma0", "chunk")
    assert all(getattr(s.method, k) == getattr(face, k) for s in runs for k in same)


# ------------------------------------------------------------------ the report's section

def test_report_section_is_computed_from_the_fit_folder(tmp_path):
    from hapjax.io.report_fit import fit_section

    assert "has not been run" in "\n".join(fit_section(tmp_path))
    folder = tmp_path / "studies" / "table2_fit"
    from hapjax.io.draw import DRAW

    fit.run_fit(method(generations=12), folder / "near", evaluator=FakeModel(), draw=DRAW)

    class Off(FakeModel):                                              # l 30 % long whatever the parameters
        def means(self, row):
            out = super().means(row)
            for sc in out:
                out[sc]["l"] = 1.3 * PAPER_MEANS[sc]["l"]
            return out

    fit.run_fit(method(generations=3), folder / "long", evaluator=Off(), draw=DRAW)
    fit.finish_study(folder, [("near", folder / "near"), ("long", folder / "long")], draw=DRAW)
    assert (folder / "region_II.png").exists() and (folder / "convergence.png").exists()
    text = "\n".join(fit_section(tmp_path))
    assert "| `near` | 1000 |" in text and "| `long` | 1000 |" in text
    assert "**Yes**: `near` matches all six" in text and "`long`" not in text.split("**Yes**")[1].split("\n")[0]
    near = next(x for x in text.splitlines() if x.startswith("- `near`"))
    import re

    moved = {k: float(v) for k, v in re.findall(r"(beta_\w+) ([0-9.]+) \(", near)}
    assert moved == {"beta_S_b": pytest.approx(2.0, rel=0.05), "beta_U_a": pytest.approx(3.0, rel=0.05)}
    assert "![region I](studies/table2_fit/region_I.png)" in text
    assert "Not finished" not in text
    (folder / "config.yaml").write_text(yaml.safe_dump(
        {"studies": {"near": {"method": "cmaes", "generations": 12}, "long": {"method": "cmaes", "generations": 3},
                     "later": {"method": "cmaes", "generations": 40}}}))
    assert "Not finished in this folder: `later` (0 of 40 generations)" in "\n".join(fit_section(tmp_path))
    (folder / "near" / "validation.csv").unlink()                       # only `long` left: the answer is no
    text = "\n".join(fit_section(tmp_path))
    assert "No configuration found matches" in text and "what gives way is l" in text
    assert "`near` (12 of 12 generations)" in text


def test_params_file_and_fit_import_without_jax():
    import subprocess
    import sys

    code = ("import sys; import hapjax.studies.params_file, hapjax.studies.fit, hapjax.io.report_fit; "
            "assert 'jax' not in sys.modules, 'jax imported'")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO)
    assert r.returncode == 0, r.stderr


def test_reproduce_takes_params(tmp_path, capsys, monkeypatch):
    import hapjax.studies.reproduce as rp

    seen = {}
    monkeypatch.setattr(rp, "reproduce", lambda out, cfg, quiet=False, **kw: seen.update(cfg=cfg))
    p = tmp_path / "p.yaml"
    p.write_text("beta_S_b: 2.0\nreading: nearest\n")
    assert main(["reproduce", "--quick", "--params", str(p), "--out", str(tmp_path / "r")]) == 0
    assert seen["cfg"].params == (("beta_S_b", 2.0),) and seen["cfg"].explore_trials == 32
    assert rp.ReproduceConfig.quick().stage_hash("explore") != seen["cfg"].stage_hash("explore")
    p.write_text("reading: nearest-decay\n")
    assert main(["reproduce", "--params", str(p), "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err
    assert "explore --params" in err and err.count("\n") == 1


@pytest.mark.parametrize("other", ["table2_fit_seed1.yaml", "table2_fit_decay_seed1.yaml",
                                   "table2_fit_omega_knn3_seed1.yaml"])
def test_the_second_seed_file_is_the_fit_on_another_seed(other):
    """studies/table2_fit_seed1.yaml, table2_fit_decay_seed1.yaml, table2_fit_omega_knn3_seed1.yaml: table2_fit.yaml's
    sub-studies each names, exactly, on another seed (so REPORT.md's comparison of the two seeds
    compares the same fit), in a folder whose name ends in the seed (REPORT's label)."""
    first = yaml.safe_load((REPO / "studies" / "table2_fit.yaml").read_text())
    second = yaml.safe_load((REPO / "studies" / other).read_text())
    assert second["out"].endswith(f"_seed{second['seed']}")
    assert second["seed"] != first["seed"] and second["out"] != first["out"]
    assert {k: v for k, v in second.items() if k not in ("seed", "out", "name", "studies")} == \
        {k: v for k, v in first.items() if k not in ("seed", "out", "name", "studies")}
    assert second["studies"] and all(second["studies"][n] == first["studies"][n] for n in second["studies"])


def test_z2_noise_is_the_spread_of_sum_z2_over_fresh_trials(tmp_path):
    """`report_fit.z2_noise` (delta method from one validation's spread) against the standard
    deviation of Σ z² over many simulated validations of the same normal model, at the
    validation's trials and at a fit's smaller trial count."""
    import numpy as np

    from hapjax.io.report_fit import z2_noise

    rng = np.random.default_rng(0)
    truth = {("I", "l"): (33.0, 4.0, 1.4), ("I", "gamma_per_l"): (0.30, 0.25, 0.032),
             ("II", "l"): (52.0, 8.0, 1.6), ("II", "gamma_per_l"): (0.50, 0.12, 0.016)}

    def sum_z2(n, rows=None):
        out = 0.0
        for (sc, q), (mu, sd, se) in truth.items():
            x = rng.normal(mu, sd, n)
            paper = {"l": 31.2, "gamma_per_l": 0.2}[q] if sc == "I" else {"l": 50.2, "gamma_per_l": 0.6}[q]
            z = (x.mean() - paper) / se
            out += z * z
            if rows is not None:
                rows.append([sc, q, x.mean(), x.std(ddof=1), n, paper, se, z])
        return out

    rows = []
    sum_z2(1000, rows)
    path = tmp_path / "validation.csv"
    with open(path, "w") as f:
        f.write("scenario,quantity,mean,std,trials,paper_mean,paper_se,z\n")
        for r in rows:
            f.write(",".join(str(v) for v in r) + "\n")
    for n in (1000, 64):
        sims = [sum_z2(n) for _ in range(3000)]
        assert z2_noise(path, None if n == 1000 else n) == pytest.approx(np.std(sims), rel=0.15), n
