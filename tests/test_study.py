"""`hapjax study FILE.yaml`: validation, the shipped study files (miniaturised), resume."""

import csv
import json
from pathlib import Path

import pytest
import yaml

from hapjax.errors import HapjaxError
from hapjax.io.cli import main
from hapjax.studies.study_file import load_study, parse_study, prepare_study, read_yaml

REPO = Path(__file__).resolve().parents[1]
NOISE = REPO / "studies" / "noise.yaml"
SENS = REPO / "studies" / "sensitivity.yaml"
LAMBDAS = [0.0, 0.1, 0.25, 0.5, 0.75, 1.0]


def rows(path):
    return list(csv.DictReader(open(path)))


def outputs(d: Path) -> dict:
    return {p.relative_to(d).as_posix(): p.read_bytes() for p in sorted(d.rglob("*"))
            if p.is_file() and p.name != "provenance.json" and ".chunks" not in p.parts}


def miniature(src: Path, dst: Path, trials=2, max_touches=12, chunk=4, plots=None) -> Path:
    """The shipped study with few, short trials (same sub-studies and settings).

    Horizon 12 and a chunk shape of 4 (on two devices) are the compiles test_sweep.py uses.
    `plots`: the sub-studies that draw their figure (default all).
    """
    doc = read_yaml(src)
    doc.pop("trials", None)
    doc.pop("chunk", None)
    for name, sub in doc["studies"].items():
        sub["trials"] = trials
        if plots is not None and name not in plots:
            sub["outputs"] = ["results", "trials"]
        if sub["study"] == "explore":
            sub["settings"]["max_touches"] = max_touches
            sub["chunk"] = chunk
    dst.write_text(yaml.safe_dump(doc, sort_keys=False))
    return dst


# ------------------------------------------------------------------ the shipped files

def test_shipped_files_validate_and_lay_out(tmp_path):
    noise = load_study(NOISE)
    assert [s.name for s in noise.subs] == ["recognition", "exploration"]
    top, runs = prepare_study(noise, tmp_path / "n")
    rec, exp = (plan for _, plan, _ in runs)
    assert rec.spec.study == "confusion" and rec.n_settings == 12 and rec.n_samples == 5
    assert dict(rec.spec.axes)["noise"] == tuple(LAMBDAS)
    assert exp.scenario_names == ["I", "II", "III"] and exp.n_settings == 3 * 6 * 2
    assert rec.spec.trials == 400

    sens = load_study(SENS)
    top, runs = prepare_study(sens, tmp_path / "s")
    plans = {sub.name: plan for sub, plan, _ in runs}
    pi = ["alpha", "beta", "beta_I_a", "beta_I_b", "beta_U_a", "beta_U_b", "beta_S_a", "beta_S_b"]
    assert list(plans)[:8] == pi and len(plans) == 9
    defaults = {"beta": 9.0, "beta_I_a": 1.0, "beta_I_b": 2.5, "beta_U_a": 4.0, "beta_U_b": 1.0,
                "beta_S_a": 3.0, "beta_S_b": 1.0}
    for name in pi:
        plan = plans[name]
        vals = dict(plan.spec.axes)[name]
        if name == "alpha":
            assert vals == (1.005, 1.0075, 1.01, 1.015, 1.02)     # α − 1 scaled
        else:
            assert vals == tuple(defaults[name] * f for f in (0.5, 0.75, 1, 1.5, 2))
        assert dict(plan.spec.axes)["fill"] == ("nearest", "prior")
        assert plan.n_settings == 3 * 5 * 2 and len(plan.groups) == 6
    m = plans["map_beta_I_a_beta_S_b"]
    assert [n for n, v in m.spec.axes if len(v) > 1] == ["beta_I_a", "beta_S_b"]
    assert "α − 1" in SENS.read_text()
    # a few minutes on a 2-core CPU (measured ≈ 4 min for 15,750 trials): total trials stay modest
    assert sum(p.n_settings * p.spec.trials for p in plans.values()) <= 20000
    assert not (tmp_path / "n").exists() and not (tmp_path / "s").exists()   # nothing written


def test_noise_study_runs_and_resumes(tmp_path, capsys):
    src = miniature(NOISE, tmp_path / "noise.yaml")
    out = tmp_path / "out"
    assert main(["study", str(src), "--out", str(out), "--quiet"]) == 0
    table = capsys.readouterr().out          # a short table of each sub-study's results
    assert "recognition [95 %]" in table and "Γ/l cm [95 %]" in table
    assert table.index("recognition/results.csv") < table.index("exploration/results.csv")
    rec = rows(out / "recognition" / "results.csv")
    assert len(rec) == 12
    assert [float(r["noise"]) for r in rec[::2]] == LAMBDAS
    assert [r["samples"] for r in rec[:2]] == ["1", "5"]
    assert rec[1]["rate_5"] == rec[1]["rate"] and rec[0]["rate_2"] == ""
    exp = rows(out / "exploration" / "results.csv")
    assert len(exp) == 36 and {r["scenario"] for r in exp} == {"I", "II", "III"}
    for sub in ("recognition", "exploration"):
        assert (out / sub / "line.png").exists() and (out / sub / "config.yaml").exists()
        assert json.loads((out / sub / "provenance.json").read_text())["seed"] == 0
    top = yaml.safe_load((out / "config.yaml").read_text())
    assert set(top["studies"]) == {"recognition", "exploration"}
    assert "sub_wall_time_s" in json.loads((out / "provenance.json").read_text())

    # resume: drop one chunk of one sub-study as if killed before it was written
    first = outputs(out)
    man_p = out / "exploration" / ".chunks" / "manifest.json"
    man = json.loads(man_p.read_text())
    man["done"] = man["done"][1:]
    man_p.write_text(json.dumps(man))
    (out / "exploration" / ".chunks" / "chunk_000000.npy").unlink()
    (out / "exploration" / "results.csv").unlink()
    kept = (out / "exploration" / ".chunks" / "chunk_000001.npy").stat().st_mtime_ns
    assert main(["study", str(src), "--out", str(out), "--quiet"]) == 0
    assert (out / "exploration" / ".chunks" / "chunk_000001.npy").stat().st_mtime_ns == kept
    assert outputs(out) == first

    # a changed study into the same folder is refused, nothing touched
    changed = miniature(NOISE, tmp_path / "noise3.yaml", trials=3)
    assert main(["study", str(changed), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "different config" in err and err.count("\n") == 1
    assert outputs(out) == first


def test_sensitivity_study_runs(tmp_path):
    src = miniature(SENS, tmp_path / "sens.yaml", trials=2, plots=["alpha", "map_beta_I_a_beta_S_b"])
    out = tmp_path / "out"
    assert main(["study", str(src), "--out", str(out), "--quiet"]) == 0
    subs = sorted(p.name for p in out.iterdir() if p.is_dir() and p.name != ".chunks")
    assert len(subs) == 9
    a = rows(out / "alpha" / "results.csv")
    assert len(a) == 30 and a[0]["alpha"] == "1.005" and a[1]["fill"] == "prior"
    assert (out / "alpha" / "line.png").exists() and not (out / "beta" / "line.png").exists()
    assert (out / "map_beta_I_a_beta_S_b" / "heatmap.png").exists()
    assert len(rows(out / "map_beta_I_a_beta_S_b" / "results.csv")) == 75


# ------------------------------------------------------------------ bad study files

GOOD = {"out": "x", "trials": 2, "studies": {"a": {"study": "explore", "settings": {"noise": [0]}}}}


def _with(path, value):
    doc = json.loads(json.dumps(GOOD))
    node = doc
    for k in path[:-1]:
        node = node[k]
    if value is KeyError:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return doc


@pytest.mark.parametrize("doc,needle", [
    (_with(["colour"], "red"), "unknown key 'colour'"),
    (_with(["studies", "a", "colour"], 1), "studies.a: unknown key 'colour'"),
    (_with(["studies", "a", "study"], KeyError), "missing key 'study'"),
    (_with(["studies", "a", "study"], "nope"), "study='nope' is not a study"),
    (_with(["trials"], KeyError), "missing key 'trials'"),
    (_with(["trials"], 0), "trials=0 is out of range"),
    (_with(["studies", "a", "settings"], {"beta_I_a": [1, 0]}), "beta_I_a=0 is out of range"),
    (_with(["studies", "a", "settings"], {"noise": -0.5}), "noise=-0.5 is out of range"),
    (_with(["studies", "a", "settings"], {"stop_coverage": 2}), "stop_coverage=2 is out of range"),
    (_with(["studies", "a", "settings"], {"beta": "x"}), "beta='x' is not a number"),
    (_with(["studies", "a", "settings"], {"wings": [1]}), "unknown parameter 'wings'"),
    (_with(["studies", "a", "settings"], {"samples": [1]}), "does not apply to the explore study"),
    (_with(["studies", "a", "outputs"], ["movie"]), "'movie' is not an output"),
    (_with(["studies", "a", "scenarios"], ["IV"]), "scenario 'IV'"),
    (_with(["studies"], {"a/b": {"study": "explore"}}), "names a folder"),
    (_with(["studies"], {}), "'studies' must be a non-empty mapping"),
])
def test_bad_study_one_line_exit_2_nothing_written(doc, needle, tmp_path, capsys):
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump(doc))
    out = tmp_path / "out"
    assert main(["study", str(f), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert needle in err and err.count("\n") == 1, err
    assert not out.exists()


def test_unreadable_and_missing_files(tmp_path, capsys):
    f = tmp_path / "s.yaml"
    f.write_text("studies: [unclosed\n")
    assert main(["study", str(f), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "unreadable YAML" in err and err.count("\n") == 1
    assert main(["study", str(tmp_path / "none.yaml"), "--out", str(tmp_path / "o")]) == 2
    assert "cannot be read" in capsys.readouterr().err
    g = tmp_path / "g.yaml"
    g.write_text(yaml.safe_dump({k: v for k, v in GOOD.items() if k != "out"}))
    assert main(["study", str(g)]) == 2
    assert "give --out" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_yaml_ranges_are_not_base_60(tmp_path):
    f = tmp_path / "r.yaml"
    f.write_text("trials: 1\nstudies:\n  a:\n    study: explore\n    settings:\n"
                 "      beta: 2:4:3\n      noise: 0:1:3\n")
    st = load_study(f)
    axes = dict(st.subs[0].spec.axes)
    assert axes["beta"] == (2.0, 3.0, 4.0) and axes["noise"] == (0.0, 0.5, 1.0)


def test_inheritance_and_confusion_without_scenarios():
    st = parse_study({"seed": 7, "trials": 3, "scenarios": ["II"], "studies": {
        "c": {"study": "confusion", "settings": {"noise": [0.5]}},
        "e": {"study": "explore", "trials": 4}}})
    c, e = st.subs
    assert c.spec.scenarios == () and c.spec.seed == 7 and c.spec.trials == 3
    assert e.spec.scenarios == ("II",) and e.spec.trials == 4 and e.spec.seed == 7
    with pytest.raises(HapjaxError, match="takes no scenario"):
        parse_study({"trials": 1, "studies": {"c": {"study": "confusion", "scenarios": ["I"]}}})
