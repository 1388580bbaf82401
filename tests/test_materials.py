"""Material tables: validation through the CLI (exit 2, one line naming field and value),
YAML/CSV round trips, `hapjax materials`, and the wiring of `hapjax calibrate`."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from hapjax.errors import HapjaxError
from hapjax.io.cli import build_parser, main
from hapjax.model.materials import COLUMNS, MATERIAL_NAMES, NUMERIC, default_table, load_table


def good_rows():
    t = default_table()
    p = {k: np.asarray(getattr(t, k), np.float32) for k in NUMERIC}
    return [{"name": n, **{k: float(p[k][i]) for k in NUMERIC}} for i, n in enumerate(t.names)]


def write_csv(path: Path, rows, columns=COLUMNS):
    lines = [",".join(columns)]
    lines += [",".join(str(r.get(c, "")) for c in columns) for r in rows]
    path.write_text("\n".join(lines) + "\n")
    return path


def write_yaml(path: Path, rows):
    path.write_text(yaml.safe_dump({"materials": rows}, sort_keys=False))
    return path


def run_cli(argv, capsys):
    rc = main(argv)
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def assert_one_line_error(rc, out, err, *needles):
    assert rc == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("hapjax: error: ")
    for n in needles:
        assert n in lines[0], (n, lines[0])


def _mutate(rows, i, **kw):
    rows = [dict(r) for r in rows]
    rows[i].update(kw)
    return rows


BAD_YAML = {
    # case: (rows transform, strings the message must contain)
    "missing column": (lambda r: [{k: v for k, v in x.items() if k != "sigma_C"} for x in r], ["sigma_C", "missing"]),
    "extra column": (lambda r: _mutate(r, 2, thermal=1.0), ["thermal", "unknown column"]),
    "zero sigma": (lambda r: _mutate(r, 3, sigma_E=0.0), ["sigma_E", "0.0", "> 0", "damp sponge"]),
    "negative sigma": (lambda r: _mutate(r, 0, sigma_C=-1.5), ["sigma_C", "-1.5", "> 0"]),
    "nan": (lambda r: _mutate(r, 4, mu_E=float("nan")), ["mu_E", "nan", "not finite"]),
    "inf": (lambda r: _mutate(r, 4, mu_C=float("inf")), ["mu_C", "inf", "not finite"]),
    "not a number": (lambda r: _mutate(r, 1, mu_C="soft"), ["mu_C", "'soft'", "not a number"]),
    "one material": (lambda r: r[:1], ["at least 2 materials", "found 1"]),
    "duplicate name": (lambda r: _mutate(r, 5, name="brick"), ["duplicate name", "'brick'"]),
}


@pytest.mark.parametrize("case", sorted(BAD_YAML))
def test_bad_yaml_table_exits_2_with_one_line(tmp_path, capsys, case):
    transform, needles = BAD_YAML[case]
    path = write_yaml(tmp_path / "bad.yaml", transform(good_rows()))
    assert_one_line_error(*run_cli(["materials", "--materials", str(path)], capsys), str(path), *needles)


BAD_CSV = {
    "missing column": (lambda p: write_csv(p, good_rows(), COLUMNS[:-1]), ["sigma_C", "missing"]),
    "extra column": (lambda p: write_csv(p, [dict(r, heat=1) for r in good_rows()], COLUMNS + ("heat",)),
                     ["heat", "unknown column"]),
    "zero sigma": (lambda p: write_csv(p, _mutate(good_rows(), 7, sigma_C=0)), ["sigma_C", "'0'", "> 0", "silicone"]),
    "non-finite": (lambda p: write_csv(p, _mutate(good_rows(), 9, mu_E="inf")), ["mu_E", "'inf'", "not finite"]),
    "too few": (lambda p: write_csv(p, good_rows()[:1]), ["at least 2 materials", "found 1"]),
    "short line": (lambda p: p.write_text(",".join(COLUMNS) + "\nacrylic,1,2\n"), ["line 2", "3 fields"]),
    "empty": (lambda p: p.write_text(""), ["empty table"]),
}


@pytest.mark.parametrize("case", sorted(BAD_CSV))
def test_bad_csv_table_exits_2_with_one_line(tmp_path, capsys, case):
    make, needles = BAD_CSV[case]
    path = tmp_path / "bad.csv"
    make(path)
    assert_one_line_error(*run_cli(["materials", "--materials", str(path)], capsys), *needles)


@pytest.mark.parametrize("name,needles", [
    ("missing.yaml", ["missing.yaml", "cannot be read"]),
    ("table.txt", ["table.txt", "unknown format", "'.txt'"]),
    ("broken.yaml", ["broken.yaml", "unreadable YAML"]),
    ("folder.yaml", ["folder.yaml", "cannot be read"]),
])
def test_unreadable_table_file(tmp_path, capsys, name, needles):
    path = tmp_path / name
    if name == "table.txt":
        path.write_text("x")
    elif name == "broken.yaml":
        path.write_text("materials: [\n  {name: a, mu_E: 1\n")
    elif name == "folder.yaml":
        path.mkdir()
    assert_one_line_error(*run_cli(["materials", "--materials", str(path)], capsys), *needles)


def test_task_material_not_in_table():
    t = default_table()
    assert t.index("M8") == 7 and t.index("silicone") == 7 and t.index("Wood") == 9 and t.index("m10") == 9
    for bad in ("granite", "M11", "M0", ""):
        with pytest.raises(HapjaxError) as e:
            t.index(bad)
        msg = str(e.value)
        assert repr(bad) in msg and "M1..M10" in msg and "\n" not in msg


def test_task_material_not_in_table_via_cli(tmp_path, capsys):
    choices = build_parser()._subparsers._group_actions[0].choices
    if "explore" not in choices:
        pytest.skip("no `hapjax explore` command")
    rc, out, err = run_cli(["explore", "--scenario", "I", "--task", "M8,granite", "--trials", "1",
                            "--out", str(tmp_path / "x"), "--quiet"], capsys)
    assert_one_line_error(rc, out, err, "'granite'", "task material")
    assert not (tmp_path / "x").exists()


def test_real_exit_code_via_subprocess(tmp_path):
    path = write_yaml(tmp_path / "bad.yaml", _mutate(good_rows(), 3, sigma_E=-2.0))
    r = subprocess.run([sys.executable, "-m", "hapjax.io.cli", "materials", "--materials", str(path)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    assert r.stdout == ""
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "sigma_E" in lines[0] and "-2.0" in lines[0]


def test_csv_and_yaml_round_trip(tmp_path, capsys):
    rng = np.random.default_rng(0)
    rows = [{"name": n, "mu_E": float(np.float32(rng.uniform(0.01, 100))),
             "sigma_E": float(np.float32(rng.uniform(1e-3, 10))),
             "mu_C": float(np.float32(rng.uniform(-5, 500))), "sigma_C": float(np.float32(rng.uniform(1e-3, 50)))}
            for n in MATERIAL_NAMES]
    a = load_table(write_yaml(tmp_path / "t.yaml", rows))
    csv_path = tmp_path / "t.csv"
    csv_path.write_text(a.to_csv())
    b = load_table(csv_path)
    c_path = tmp_path / "t2.yaml"
    write_yaml(c_path, [{"name": n, **{k: float(np.asarray(getattr(b, k))[i]) for k in NUMERIC}}
                        for i, n in enumerate(b.names)])
    c = load_table(c_path)
    for k in NUMERIC:
        want = np.asarray([r[k] for r in rows], np.float32)
        for t in (a, b, c):
            assert np.array_equal(np.asarray(getattr(t, k)), want), k  # bit-exact float32
    assert a.names == b.names == c.names == MATERIAL_NAMES
    # `hapjax materials` on the CSV prints the same CSV, numbered, and that reads back too
    rc, out, err = run_cli(["materials", "--materials", str(csv_path)], capsys)
    assert rc == 0 and err == "" and out == a.to_csv(numbered=True)
    assert [ln.split(",", 1)[1] for ln in out.splitlines()] == csv_path.read_text().splitlines()
    (tmp_path / "n.csv").write_text(out)
    assert load_table(tmp_path / "n.csv").names == a.names
    (tmp_path / "bad.csv").write_text(out.replace("M2,", "M7,"))
    rc, _, err = run_cli(["materials", "--materials", str(tmp_path / "bad.csv")], capsys)
    assert rc == 2 and "expected 'M2'" in err


def test_materials_command_prints_the_default_table(capsys):
    rc, out, err = run_cli(["materials"], capsys)
    assert rc == 0 and err == ""
    lines = out.strip().splitlines()
    assert lines[0] == "material,name,mu_E,sigma_E,mu_C,sigma_C"
    assert [ln.split(",")[0] for ln in lines[1:]] == [f"M{i}" for i in range(1, 11)]   # M8 is silicone
    lines = [ln.split(",", 1)[1] for ln in lines]
    assert [ln.split(",")[0] for ln in lines[1:]] == list(MATERIAL_NAMES)
    t = default_table()
    for i, ln in enumerate(lines[1:]):
        vals = np.asarray([float(x) for x in ln.split(",")[1:]], np.float32)
        assert np.array_equal(vals, np.asarray([np.asarray(getattr(t, k))[i] for k in NUMERIC], np.float32))


# ---------------------------------------------------------------------------- hapjax calibrate

def test_calibrate_command_is_wired(tmp_path, capsys, monkeypatch):
    """`hapjax calibrate` calls fit_table(seed=…) and write_table (the fit itself is stubbed)."""
    cal = pytest.importorskip("hapjax.studies.calibrate")
    seen = {}

    def fake_fit(seed=0, **kw):
        seen["seed"] = seed
        return default_table(), {"method": "stub", "seed": seed}

    monkeypatch.setattr(cal, "fit_table", fake_fit)
    out = tmp_path / "fitted.yaml"
    rc, stdout, err = run_cli(["calibrate", "--out", str(out), "--seed", "3", "--quiet"], capsys)
    assert rc == 0, err
    assert seen == {"seed": 3}
    t = load_table(out)
    for k in NUMERIC:
        assert np.array_equal(np.asarray(getattr(t, k)), np.asarray(getattr(default_table(), k)))
    assert str(out) in stdout


@pytest.mark.parametrize("argv,needles", [
    (["calibrate"], ["--out"]),
    (["calibrate", "--out", "{tmp}/t.csv"], ["unknown format", "'.csv'"]),
    (["calibrate", "--out", "{tmp}/nowhere/t.yaml"], ["does not exist"]),
    (["calibrate", "--out", "{tmp}/t.yaml", "--seed", "x"], ["--seed", "'x'"]),
    (["calibrate", "--out", "{tmp}/t.yaml", "--seed", "-1"], ["--seed", "-1"]),
])
def test_calibrate_rejects_bad_arguments(tmp_path, capsys, argv, needles):
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    assert_one_line_error(*run_cli(argv, capsys), *needles)
    assert list(tmp_path.iterdir()) == []
