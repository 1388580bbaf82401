"""A user's own material table of N >= 2 materials: loading, scenarios, tasks, the trial kernels
(replayed by the NumPy reference), confusion tables N × N in the paper's layout, the CLI."""

import csv
from pathlib import Path

import numpy as np
import pytest
import reference as R
import yaml

from hapjax.errors import HapjaxError
from hapjax.io.cli import main
from hapjax.model.materials import load_table
from hapjax.model.params import ExploreParams
from hapjax.model.scenarios import load_scenario
from hapjax.studies import confusion as cf
from hapjax.studies.simulate import simulate

ROWS4 = [dict(name="felt", mu_E=1.0, sigma_E=0.2, mu_C=5.0, sigma_C=1.0),
         dict(name="steel", mu_E=3.0, sigma_E=0.3, mu_C=0.5, sigma_C=0.1),
         dict(name="rubber", mu_E=2.0, sigma_E=0.4, mu_C=2.5, sigma_C=0.5),
         dict(name="cork", mu_E=4.0, sigma_E=0.5, mu_C=3.5, sigma_C=0.6)]


def write_table(path: Path, rows) -> Path:
    path.write_text(yaml.safe_dump({"materials": rows}, sort_keys=False))
    return path


def map4() -> np.ndarray:
    """8 × 10 × 1, material numbers 1..4: felt | cork on the right, steel top left, rubber."""
    m = np.ones((8, 10, 1), np.int16)
    m[:, 5:] = 3
    m[:4, :5] = 2
    m[6:, 7:] = 4
    return m


@pytest.fixture(scope="module")
def t4(tmp_path_factory):
    return write_table(tmp_path_factory.mktemp("t4") / "m4.yaml", ROWS4)


def cli(argv, capsys):
    rc = main(argv)
    return rc, capsys.readouterr().err


def test_tables_of_any_size(tmp_path):
    for n in (2, 4, 13):
        rows = [dict(name=f"mat{i}", mu_E=1.0 + i, sigma_E=0.5, mu_C=2.0 + i, sigma_C=0.5)
                for i in range(n)]
        t = load_table(write_table(tmp_path / f"t{n}.yaml", rows))
        assert t.n == n and t.mu_E.shape == (n,) and t.index(f"M{n}") == n - 1
    c = tmp_path / "t4.csv"
    c.write_text(load_table(write_table(tmp_path / "t4.yaml", ROWS4)).to_csv())
    assert load_table(c).names == ("felt", "steel", "rubber", "cork")
    with pytest.raises(HapjaxError, match="expected 10 materials, found 4"):
        load_table(c, expected_n=10)


@pytest.mark.parametrize("rows, needle", [
    (ROWS4[:1], "at least 2 materials are needed, found 1"),
    ([], "at least 2 materials are needed, found 0"),
    (ROWS4[:2] + [dict(ROWS4[2], name="FELT")], "duplicate name 'FELT'"),
    ([dict(ROWS4[0], name="M2")] + ROWS4[1:], "name 'M2' would mean material 2"),
    (ROWS4[:3] + [dict(ROWS4[3], sigma_C=0)], "sigma_C=0 must be > 0"),
])
def test_bad_tables_refused(tmp_path, capsys, rows, needle):
    rc, err = cli(["materials", "--materials", str(write_table(tmp_path / "b.yaml", rows))], capsys)
    assert rc == 2 and err.count("\n") == 1 and needle in err, err


def test_npy_scenario_and_tasks_with_four_materials(t4, tmp_path):
    table = load_table(t4)
    np.save(tmp_path / "s.npy", map4())
    sc = load_scenario(str(tmp_path / "s.npy"), table, start="7,2,0", task="felt,rubber")
    assert tuple(int(x) for x in sc.task) == (0, 2) and sc.shape == (8, 10, 1)
    assert tuple(int(x) for x in load_scenario(str(tmp_path / "s.npy"), table, start="0,0,0",
                                               task="M4,M3").task) == (3, 2)
    bad = map4()
    bad[0, 0, 0] = 5
    np.save(tmp_path / "bad.npy", bad)
    with pytest.raises(HapjaxError, match="value 5 is not a material number 1..4"):
        load_scenario(str(tmp_path / "bad.npy"), table, start="0,0,0", task="M1,M3")
    with pytest.raises(HapjaxError, match="allowed: M1..M4"):
        load_scenario(str(tmp_path / "s.npy"), table, start="0,0,0", task="M1,M10")


@pytest.mark.parametrize("fill", ["nearest", pytest.param("prior", marks=pytest.mark.slow)])
def test_kernel_trials_with_four_materials_match_the_reference(t4, tmp_path, fill):
    """The trial kernels take N from the table: with 4 materials the NumPy reference, fed the
    trace's samples, retraces every path."""
    table = load_table(t4)
    np.save(tmp_path / "s.npy", map4())
    sc = load_scenario(str(tmp_path / "s.npy"), table, start="7,2,0", task="felt,rubber")
    run = simulate(sc, 3, table=table, fill=fill, noise=0.3, max_touches=12, chunk=4, trace=True)
    m = np.asarray(sc.materials)
    for i in range(3):
        l = int(run.l[i])
        ref = R.numpy_trial(table.as_numpy(), m, np.asarray(sc.start), (0, 2),
                            ExploreParams(noise=0.3, max_touches=12), fill,
                            np.stack([run.e[i, :l], run.c[i, :l]], axis=-1),
                            follow=run.path[i, :l], tie_tol=1e-4)
        assert ref["l"] == l and np.array_equal(ref["path"], run.path[i, :l])
        assert ref["gamma"] == pytest.approx(float(run.gamma[i]), rel=1e-4, abs=1e-4)


def test_confusion_tables_n_by_n_in_the_paper_layout(t4, tmp_path, capsys):
    out = tmp_path / "c"
    rc, err = cli(["confusion", "--materials", str(t4), "--trials", "30", "--samples", "1,3",
                   "--quiet", "--out", str(out)], capsys)
    assert rc == 0, err
    for k in (0, 2):
        rows = list(csv.reader(open(out / f"confusion_k{k}.csv")))
        assert rows[0] == ["true\\perceived", "M1", "M2", "M3", "M4"]
        assert [r[0] for r in rows[1:]] == ["M1", "M2", "M3", "M4"]
        counts = cf.read_confusion_csv(out / f"confusion_k{k}.csv")
        assert counts.shape == (4, 4) and (counts.sum(1) == 30).all()
        assert (out / f"confusion_k{k}.png").stat().st_size > 0
    rec = list(csv.DictReader(open(out / "recognition.csv")))
    assert {r["material"] for r in rec} == {"M1", "M2", "M3", "M4", "average"}
    assert all(r["paper_rate"] == "" for r in rec)      # the paper's tables are 10 × 10


def test_confusion_sweep_with_four_materials(t4, tmp_path, capsys):
    rc, err = cli(["sweep", "--study", "confusion", "--materials", str(t4), "--trials", "5",
                   "--set", "noise=0,0.5", "--quiet", "--out", str(tmp_path / "c")], capsys)
    assert rc == 0, err
    rows = list(csv.DictReader(open(tmp_path / "c" / "results.csv")))
    assert [int(r["decisions"]) for r in rows] == [20, 20]         # 5 trials × 4 materials
    trials = list(csv.DictReader(open(tmp_path / "c" / "trials" / "setting_0001.csv")))
    assert sorted({r["material"] for r in trials}) == ["1", "2", "3", "4"]
