"""Results as data from Python (`hapjax.sweep(...).frame()`, `ExploreRun.to_frame()`), one-line
API errors, the terminal table of a sweep, the same interval in every file, and layers that point
one way (io → studies → engine → model)."""

import ast
import json
from pathlib import Path

import numpy as np
import pytest

import hapjax
from hapjax.errors import HapjaxError
from hapjax.io.cli import main

ROOT = Path(hapjax.__file__).resolve().parent
SETS = {"noise": [0, 0.5], "max_touches": [12]}


@pytest.fixture(scope="module")
def res(tmp_path_factory):
    # chunks of 4 trials, 12 touches, on two devices: the compiled kernel of the studies' tests
    return hapjax.sweep("explore", 4, SETS, scenarios=["I"], chunk=4, out=tmp_path_factory.mktemp("api") / "s")


def test_sweep_returns_frames(res):
    df = res.frame()
    assert len(df) == 2 and list(df["noise"]) == [0.0, 0.5]
    assert {"gamma_per_l_mean", "gamma_per_l_lo", "l_hi", "covered_rate"} <= set(df.columns)
    assert (df["l_lo"] >= 0).all() and (df["l_hi"] <= 12).all() and (df["gamma_per_l_lo"] >= 0).all()
    tr = res.frame(trials=True)
    assert len(tr) == 8 and list(tr.columns[:3]) == ["setting", "noise", "max_touches"]
    assert sorted(set(tr["setting"])) == [0, 1]
    assert (res.out / "line.png").exists()
    assert "2 settings × 4 trials" in repr(res)


def test_the_same_trials_give_the_same_interval_everywhere(res, tmp_path):
    """simulate's summary.json numbers and the sweep's results.csv row of the same trials."""
    run = hapjax.simulate("I", 4, noise=0.0, max_touches=12, seed=0, setting=0)
    s = run.summary()
    row = res.frame().iloc[0]
    for q in ("l", "gamma", "gamma_per_l"):
        assert s[q]["ci95"] == pytest.approx([row[f"{q}_lo"], row[f"{q}_hi"]], rel=1e-6, abs=1e-9), q
    assert s["covered_ci95"] == pytest.approx([row["covered_lo"], row["covered_hi"]])
    df = run.to_frame()
    assert list(df.columns) == ["scenario", "trial", "l", "gamma", "gamma_per_l", "covered"]
    assert len(df) == 4 and df["l"].tolist() == run.l.tolist() and df["covered"].dtype == bool


@pytest.mark.parametrize("kw, needle", [
    (dict(sets={"noise": [0, 0.5], "alpha": "x"}), "alpha"),
    (dict(sets="noise"), "mapping"),
    (dict(sets=[("noise",)]), "pair"),
    (dict(sets={"noise": "1:0:3"}), "swap them"),
    (dict(sets={"nosie": [0]}), "nosie"),
])
def test_api_errors_are_one_line(kw, needle, tmp_path):
    with pytest.raises(HapjaxError) as e:
        hapjax.sweep("explore", 2, out=tmp_path / "x", **kw)
    assert needle in str(e.value) and "\n" not in str(e.value)
    from hapjax.studies.sweep import make_spec

    assert make_spec("explore", 3, sets={"noise": [0, 0.5]}).axes == (("noise", (0.0, 0.5)),)


def test_sweep_command_ends_with_a_table(tmp_path, capsys):
    rc = main(["sweep", "--study", "confusion", "--trials", "5", "--set", "noise=0,0.5", "--quiet",
               "--out", str(tmp_path / "c")])
    out = capsys.readouterr().out
    assert rc == 0
    lines = out.strip().splitlines()
    assert "2 settings" in lines[0] and "recognition [95 %]" in lines[1] and len(lines) == 4
    assert lines[2].split()[0] == "0.0" and "[" in lines[2]


def test_layers_point_one_way():
    """No module of model, engine or studies imports a layer above it (io → studies → engine → model)."""
    below = {"model": ("hapjax.io", "hapjax.studies", "hapjax.engine"), "engine": ("hapjax.io", "hapjax.studies"),
             "studies": ("hapjax.io",)}
    bad = []
    for layer, banned in below.items():
        for f in (ROOT / layer).rglob("*.py"):
            for node in ast.walk(ast.parse(f.read_text())):
                names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                         else [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
                bad += [f"{f.relative_to(ROOT)}: {n}" for n in names if n.startswith(banned)]
    assert bad == []


def test_summary_json_intervals_respect_ranges(tmp_path, capsys):
    out = tmp_path / "e"
    # test_explore's CLI settings (4 trials, 40 touches): one compile for both
    assert main(["explore", "--scenario", "I", "--trials", "4", "--max-touches", "40", "--quiet",
                 "--out", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert 0 <= s["l"]["ci95"][0] <= s["l"]["mean"] <= s["l"]["ci95"][1] <= 40
    assert np.all(np.asarray(s["gamma_per_l"]["ci95"]) >= 0)
