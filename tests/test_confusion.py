"""`hapjax confusion`: files in the paper's layout, the key convention, input validation, and
the statistical reproduction of the paper's Table I with the shipped table."""

import json
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hapjax.engine import classify
from hapjax.io.cli import main
from hapjax.model.materials import default_table, default_table_metadata
from hapjax.studies import confusion as cf

PAPER_DIR = Path(cf.__file__).resolve().parents[1] / "data" / "paper"


def run_cli(argv, capsys):
    rc = main(argv)
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


# ---------------------------------------------------------------------------- pure helpers

def test_paper_tables_load_and_have_the_published_averages():
    p = cf.paper_confusions()
    assert set(p) == {1, 5}
    for t in p.values():
        assert t.shape == (10, 10) and np.all(t.sum(1) == 400)
    r = cf.recognition(np.stack([p[1], p[5]]))
    np.testing.assert_allclose(r["average"], [2782 / 4000, 3647 / 4000])
    assert np.trace(p[1]) == 2782 and np.trace(p[5]) == 3647


def test_csv_writer_reproduces_the_paper_files_byte_for_byte():
    for s, name in cf.PAPER_FILES.items():
        text = (PAPER_DIR / name).read_text()
        assert cf.format_confusion_csv(cf.paper_confusion(s)) == text


def test_wilson_interval_and_tv():
    lo, hi = cf.wilson_interval(np.array([0, 50, 100]), 100)
    np.testing.assert_allclose(lo, [0.0, 0.4038315, 0.9630065], atol=1e-6)
    np.testing.assert_allclose(hi, [0.0369935, 0.5961685, 1.0], atol=1e-6)
    a = np.array([[10, 0], [5, 5]])
    b = np.array([[5, 5], [1, 1]])
    np.testing.assert_allclose(cf.row_tv(a, b), [0.5, 0.0])
    np.testing.assert_allclose(cf.mean_row_tv(a, b), 0.25)


def test_counts_follow_the_key_convention():
    """confusion_counts == counts of classify_batch on fold_in(fold_in(fold_in(key(seed), r), m), t),
    r = the level's position under independent streams (0 for every level under common ones: the
    first level's counts are the same either way)."""
    t = default_table()
    trials, seed, noises = 37, 5, (0.5, 0.0)
    counts = cf.confusion_counts(t, trials, samples=(1, 5), noises=noises, seed=seed, streams="independent")
    common = cf.confusion_counts(t, trials, samples=(1, 5), noises=noises[::-1], seed=seed)
    assert np.array_equal(counts[0], common[1])
    n = 10 * trials
    m = np.repeat(np.arange(10), trials)
    tt = np.tile(np.arange(trials), 10)
    pad = 1024 - n  # the batch shape of test_perception: one compile for both files
    mp, tp = np.concatenate([m, np.zeros(pad, int)]), np.concatenate([tt, np.zeros(pad, int)])
    fold = jax.jit(jax.vmap(lambda k, a, b: jax.random.fold_in(jax.random.fold_in(k, a), b), in_axes=(None, 0, 0)))
    for s, lam in enumerate(noises):
        keys = fold(jax.random.fold_in(jax.random.key(seed), s), jnp.asarray(mp), jnp.asarray(tp))
        d = np.asarray(classify.classify_batch(t, jnp.asarray(mp, jnp.int32), jnp.full(mp.shape, lam), keys, 5))[:n]
        for j, k in enumerate((0, 4)):
            ref = np.zeros((10, 10), np.int64)
            np.add.at(ref, (m, d[:, k]), 1)
            assert np.array_equal(counts[s, j], ref)


# ---------------------------------------------------------------------------- the command

def test_cli_writes_the_paper_layout(tmp_path, capsys):
    out = tmp_path / "run"
    rc, stdout, err = run_cli(["confusion", "--trials", "30", "--seed", "2", "--out", str(out), "--quiet"], capsys)
    assert rc == 0, err
    assert err == ""
    want = cf.confusion_counts(default_table(), 30, samples=(1, 5), noises=(0.5,), seed=2)[0]
    for j, k in enumerate((0, 4)):
        text = (out / f"confusion_k{k}.csv").read_text()
        paper_text = (PAPER_DIR / f"confusion_k{k}.csv").read_text()
        assert text.splitlines()[0] == paper_text.splitlines()[0] == "true\\perceived," + ",".join(
            f"M{i}" for i in range(1, 11))
        assert [ln.split(",")[0] for ln in text.splitlines()[1:]] == [f"M{i}" for i in range(1, 11)]
        got = cf.read_confusion_csv(out / f"confusion_k{k}.csv")
        assert np.array_equal(got, want[j]) and np.all(got.sum(1) == 30)
        assert (out / f"confusion_k{k}.png").stat().st_size > 10_000
    assert (out / "gaussians.png").stat().st_size > 10_000
    assert not (out / "noise_recognition.png").exists()
    # recognition.csv: per material and average, per sample count, with intervals and TV
    rows = [ln.split(",") for ln in (out / "recognition.csv").read_text().strip().splitlines()]
    assert rows[0] == ["noise", "samples", "k", "material", "name", "correct", "trials", "rate",
                       "ci95_low", "ci95_high", "paper_rate", "tv_paper"]
    assert len(rows) == 1 + 2 * 11
    avg = [r for r in rows[1:] if r[3] == "average"]
    assert [r[1] for r in avg] == ["1", "5"]
    for r, j in zip(avg, (0, 1)):
        assert int(r[5]) == np.trace(want[j]) and int(r[6]) == 300
        assert float(r[8]) <= float(r[7]) <= float(r[9])
        np.testing.assert_allclose(float(r[11]), cf.mean_row_tv(want[j], cf.paper_confusion(int(r[1]))), atol=1e-6)
    doc = json.loads((out / "recognition.json").read_text())
    assert doc["trials_per_material"] == 30 and doc["samples"] == [1, 5] and doc["noise"] == [0.5]
    assert [r["k"] for r in doc["results"]] == [0, 4]
    assert len(doc["results"][0]["materials"]) == 10
    assert doc["results"][1]["average"]["tv_paper"] == pytest.approx(float(avg[1][11]), abs=1e-6)
    assert "average recognition" in stdout and "mean row TV" in stdout


def test_cli_several_noise_levels_layout(tmp_path, capsys):
    out = tmp_path / "noise"
    rc, stdout, err = run_cli(["confusion", "--trials", "40", "--noise", "1,0.5", "--samples", "5,1",
                               "--out", str(out), "--quiet"], capsys)
    assert rc == 0, err
    counts = cf.confusion_counts(default_table(), 40, samples=(5, 1), noises=(1.0, 0.5), seed=0)
    for i, d in enumerate(("noise_1", "noise_0.5")):
        for j, k in enumerate((4, 0)):
            assert np.array_equal(cf.read_confusion_csv(out / d / f"confusion_k{k}.csv"), counts[i, j])
            assert (out / d / f"confusion_k{k}.png").exists()
    # no unlabelled table at the top that is silently one of the levels
    assert not list(out.glob("confusion_k*"))
    assert (out / "noise_recognition.png").stat().st_size > 10_000
    doc = json.loads((out / "recognition.json").read_text())
    assert doc["layout"]["dirs"] == {"1": "noise_1", "0.5": "noise_0.5"}
    assert [(r["noise"], r["samples"], r["setting"]) for r in doc["results"]] == [
        (1.0, 5, 0), (1.0, 1, 0), (0.5, 5, 1), (0.5, 1, 1)]
    with_tv = [(r["noise"], r["samples"]) for r in doc["results"] if r["average"]["tv_paper"] is not None]
    assert sorted(with_tv) == [(0.5, 1), (0.5, 5)]
    assert len(stdout.strip().splitlines()) == 1 + 4 + 1
    # the same folder: another run is refused with one line, --force replaces it whole
    rc, _, err = run_cli(["confusion", "--trials", "40", "--out", str(out), "--quiet"], capsys)
    assert rc == 2 and err.count("\n") == 1 and "--force" in err
    rc, _, err = run_cli(["confusion", "--trials", "40", "--out", str(out), "--quiet", "--force"], capsys)
    assert rc == 0, err
    assert not list(out.glob("noise_*")) and (out / "confusion_k0.csv").exists()


@pytest.mark.parametrize("argv,needles", [
    (["--trials", "0"], ["trials=0", ">= 1"]),
    (["--trials", "100000000"], ["trials=100000000", "<="]),
    (["--trials", "-5"], ["trials=-5"]),
    (["--trials", "many"], ["--trials='many'", "integer"]),
    (["--samples", "0,5"], ["samples=0"]),
    (["--samples", "1,,5"], ["--samples"]),
    (["--samples", "5,5"], ["duplicate"]),
    (["--noise", "-0.5"], ["noise=-0.5", ">= 0"]),
    (["--noise", "nan"], ["noise=nan"]),
    (["--noise", "0.5,0.50"], ["duplicate noise level"]),
    (["--seed", "-1"], ["seed=-1"]),
    (["--chunk", "0"], ["chunk=0"]),
    (["--materials", "{tmp}/nope.yaml"], ["nope.yaml", "cannot be read"]),
    (["--materials", "{tmp}/bad.csv"], ["sigma_E", "'-1'", "> 0"]),
    (["--out", "{tmp}/bad.csv/sub"], ["bad.csv", "not a folder"]),
])
def test_cli_rejects_bad_input_and_writes_nothing(tmp_path, capsys, argv, needles):
    bad = tmp_path / "bad.csv"
    bad.write_text("name,mu_E,sigma_E,mu_C,sigma_C\n" + "".join(f"m{i},1,-1,1,1\n" for i in range(10)))
    out = tmp_path / "out"
    argv = ["confusion", "--out", str(out), "--quiet"] + [a.replace("{tmp}", str(tmp_path)) for a in argv]
    rc, stdout, err = run_cli(argv, capsys)
    assert rc == 2 and stdout == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("hapjax: error: ")
    for n in needles:
        assert n in lines[0], (n, lines[0])
    assert not out.exists()


def test_cli_requires_out(capsys):
    rc, stdout, err = run_cli(["confusion", "--trials", "10"], capsys)
    assert rc == 2 and "--out" in err and len(err.strip().splitlines()) == 1


# ---------------------------------------------------------------------------- reproduction

@pytest.mark.xfail(bool(default_table_metadata().get("placeholder")), strict=True,
                   reason="the shipped default table is still a placeholder, not the fitted table")
def test_default_table_reproduces_table_one():
    """With the shipped (fitted) table: mean row TV ≤ 0.06 and average recognition within 2.5
    points of the paper's 69.6 % (k=0) and 91.2 % (k=4), 1000 trials per material."""
    counts = cf.confusion_counts(default_table(), 1000, samples=(1, 5), noises=(0.5,), seed=0)[0]
    paper = cf.paper_confusions()
    rec = cf.recognition(counts)["average"]
    for j, s in enumerate((1, 5)):
        tv = cf.mean_row_tv(counts[j], paper[s])
        target = np.trace(paper[s]) / paper[s].sum()
        assert tv <= 0.06, (s, tv)
        assert abs(rec[j] - target) <= 0.025, (s, rec[j], target)
