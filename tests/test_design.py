"""Sweeps over design points: `--design FILE.csv`, `design:` in a study and `make_spec(design=...)`."""

import csv
import itertools
from pathlib import Path

import pytest
from test_sweep import assert_same_files, files_of

from hapjax.errors import HapjaxError
from hapjax.io.cli import main
from hapjax.studies import sweep
from hapjax.studies.sweep.design import design_text, parse_design, product_axes, read_design


def cli(argv, capsys):
    rc = main(argv)
    return rc, capsys.readouterr().err


def write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


# the compile the other sweep tests use: horizon 12, chunk shape 4 on two devices
BASE = ["sweep", "--study", "explore", "--trials", "5", "--scenario", "I,III", "--chunk", "3",
        "--quiet"]


@pytest.mark.parametrize("text,needle", [
    ("", "empty file"),
    ("\n\n", "empty file"),
    ("noise,max_touches\n", "no settings"),
    ("nosuch\n1\n", "unknown parameter 'nosuch'"),
    ("samples\n1\n", "does not apply to the explore study"),
    ("noise,noise\n0,1\n", "column 'noise' is given twice"),
    ("noise,\n0,1\n", "the header must name one parameter per column"),
    ("noise,max_touches\n0,12\n-1,12\n", "line 3: noise='-1' is out of range"),
    ("noise,max_touches\nnan,12\n", "line 2: noise='nan' is not finite"),
    ("beta\ninf\n", "beta='inf' is not finite"),
    ("noise,max_touches\n0.5,2.5\n", "max_touches='2.5' is not an integer"),
    ("noise,max_touches\n0.5\n", "line 2: 1 values for 2 columns"),
    ("noise,max_touches\n,12\n", "noise is empty"),
    ("fill\nsideways\n", "fill='sideways' is not allowed"),
    ("beta_S_b\n0\n", "beta_S_b='0' is out of range"),
])
def test_bad_design_file_exit_2_one_line_nothing_written(text, needle, tmp_path, capsys):
    d = write(tmp_path / "d.csv", text)
    out = tmp_path / "out"
    rc, err = cli(BASE + ["--design", str(d), "--out", str(out)], capsys)
    assert rc == 2 and needle in err, err
    assert err.count("\n") == 1 and err.startswith("hapjax: error:")
    assert not out.exists()


def test_design_and_set_exclude_each_other(tmp_path, capsys):
    d = write(tmp_path / "d.csv", "noise\n0\n")
    rc, err = cli(BASE + ["--design", str(d), "--set", "beta=9", "--out", str(tmp_path / "o")], capsys)
    assert rc == 2 and "exclude each other" in err and not (tmp_path / "o").exists()
    rc, err = cli(BASE + ["--design", str(tmp_path / "none.csv"), "--out", str(tmp_path / "o")], capsys)
    assert rc == 2 and "cannot be read" in err and not (tmp_path / "o").exists()


def test_parse_design_forms_agree(tmp_path):
    f = write(tmp_path / "d.csv", "beta, fill\n9,prior\n\n4.5 ,nearest\n")
    names, rows = read_design(f, "explore")
    assert names == ["beta", "fill"] and rows == [(9.0, "prior"), (4.5, "nearest")]
    assert parse_design({"beta": [9, 4.5], "fill": ["prior", "nearest"]}, "explore") == (names, rows)
    assert parse_design((["beta", "fill"], [[9, "prior"], [4.5, "nearest"]]), "explore") == (names, rows)
    # design_text reads back to the same values, floats exactly
    g = write(tmp_path / "g.csv", design_text(["beta"], [(1.2345678901234567,), (2.0,)]))
    assert read_design(g, "explore")[1] == [(1.2345678901234567,), (2.0,)]
    with pytest.raises(HapjaxError, match="different lengths"):
        parse_design({"beta": [9, 4.5], "noise": [0]}, "explore")


def test_product_axes_recognises_exactly_the_product():
    rows = list(itertools.product([0.0, 0.6], [7, 12]))
    assert product_axes(["noise", "max_touches"], rows) == (("noise", (0.0, 0.6)),
                                                             ("max_touches", (7, 12)))
    assert product_axes(["noise", "max_touches"], rows[::-1]) == (("noise", (0.6, 0.0)),
                                                                  ("max_touches", (12, 7)))
    by_second = sorted(rows, key=lambda r: r[1])     # the first name fastest: not product order
    assert product_axes(["noise", "max_touches"], by_second) is None
    assert product_axes(["noise", "max_touches"], rows[:3]) is None        # not all combinations
    assert product_axes(["noise", "max_touches"], rows + rows[:1]) is None  # a repeated row


def test_design_listing_a_product_gives_byte_identical_outputs(tmp_path, capsys):
    a, b = tmp_path / "a", tmp_path / "b"
    assert main(BASE + ["--set", "noise=0,0.6", "--set", "max_touches=7,12", "--out", str(a)]) == 0
    d = write(tmp_path / "d.csv", "noise,max_touches\n0,7\n0,12\n0.6,7\n0.6,12\n")
    assert main(BASE + ["--design", str(d), "--out", str(b)]) == 0
    assert_same_files(a, b)
    assert {"config.yaml", "results.csv", "trials/setting_0007.csv", "heatmap.png"} <= set(files_of(a))
    # and a design resumes the product's run (same config): rerunning writes the same files
    assert main(BASE + ["--design", str(d), "--out", str(a)]) == 0
    assert_same_files(a, b)


def test_scattered_design_runs_its_rows_as_settings(tmp_path):
    # the first three settings of a product, i.e. not a product: setting s keeps its keys, so its
    # results and trials are those of setting s of the product run
    prod = sweep.make_spec("explore", 5, [("noise", "0,0.6"), ("max_touches", "7,12")])
    full = sweep.run_sweep(prod, tmp_path / "p", chunk=3, quiet=True)
    rows = [(0.0, 7), (0.0, 12), (0.6, 7)]
    spec = sweep.make_spec("explore", 5, design=(["noise", "max_touches"], rows))
    assert spec.design is not None and spec.axes == ()
    part = sweep.run_sweep(spec, tmp_path / "d", chunk=4, quiet=True)
    ra = open(full / "results.csv").read().splitlines()
    rb = open(part / "results.csv").read().splitlines()
    assert rb == ra[:4]
    for s in range(3):
        name = f"trials/setting_{s:04d}.csv"
        assert (part / name).read_bytes() == (full / name).read_bytes()
    cfg = (part / "config.yaml").read_text()
    assert "design:" in cfg and "rows: 3" in cfg and "sha256" in cfg and "sweep:" not in cfg
    assert not list(part.glob("*.png"))          # scattered points: no line or heatmap


# a compile per static group and chunk; test_scattered_design_compiles_once_per_static_group stays
# in the default run
@pytest.mark.slow
def test_design_static_columns_group_and_chunking_does_not_matter(tmp_path):
    rows = [("prior", 0.0, 12), ("nearest", 0.6, 7), ("prior", 0.6, 12), ("nearest", 0.0, 9)]
    spec = sweep.make_spec("explore", 3, design=(["fill", "noise", "max_touches"], rows),
                           scenarios=["I", "III"])
    plan = sweep.plan_sweep(spec, chunk=3, n_devices=2)
    assert plan.n_settings == 8 and plan.horizon == 12
    assert [g.key for g in plan.groups] == [(0, "prior", "first", "pi_tar"), (0, "nearest", "first", "pi_tar"),
                                            (1, "prior", "first", "pi_tar"), (1, "nearest", "first", "pi_tar")]
    assert list(plan.groups[0].settings) == [0, 2] and plan.settings[5]["noise"] == 0.6
    a = sweep.run_sweep(spec, tmp_path / "a", chunk=3, quiet=True)
    b = sweep.run_sweep(spec, tmp_path / "b", chunk=4, quiet=True)
    assert_same_files(a, b)
    res = list(csv.DictReader(open(a / "results.csv")))
    assert [r["fill"] for r in res[:4]] == ["prior", "nearest", "prior", "nearest"]
    assert [r["scenario"] for r in res] == ["I"] * 4 + ["III"] * 4
    # a changed design into the same folder is another run: refused
    other = sweep.make_spec("explore", 3, design=(["fill", "noise", "max_touches"], rows[::-1]),
                            scenarios=["I", "III"])
    with pytest.raises(HapjaxError, match="different config"):
        sweep.run_sweep(other, a, chunk=3, quiet=True)


def test_study_file_design_key(tmp_path, capsys):
    d = write(tmp_path / "d.csv", "noise,max_touches\n0.6,12\n0,7\n")
    y = write(tmp_path / "s.yaml", f"trials: 2\nchunk: 4\nstudies:\n  pts:\n    study: explore\n"
                                   f"    design: {d}\n")
    assert main(["study", str(y), "--out", str(tmp_path / "o"), "--quiet"]) == 0
    res = list(csv.DictReader(open(tmp_path / "o" / "pts" / "results.csv")))
    assert [(r["noise"], r["max_touches"]) for r in res] == [("0.6", "12"), ("0.0", "7")]
    bad = write(tmp_path / "b.yaml", f"trials: 2\nstudies:\n  pts:\n    study: explore\n"
                                     f"    design: {d}\n    settings: {{beta: 9}}\n")
    rc, err = cli(["study", str(bad), "--out", str(tmp_path / "q"), "--quiet"], capsys)
    assert rc == 2 and "exclude each other" in err and not (tmp_path / "q").exists()


def test_scattered_design_compiles_once_per_static_group(tmp_path):
    import numpy as np

    from hapjax.engine import cache as executables
    from hapjax.engine import kernels as explore

    explore.run_batch.clear_cache()       # then one entry per trace of the kernel (executable cache off)
    rng = np.random.default_rng(0)
    rows = [(float(a), float(b), 12) for a, b in zip(rng.uniform(0, 1, 20), rng.uniform(4.5, 18, 20))]
    spec = sweep.make_spec("explore", 1, design=(["noise", "beta", "max_touches"], rows),
                           scenarios=["I", "II"])
    assert spec.design is not None
    with executables.off():
        out = sweep.run_sweep(spec, tmp_path / "s", chunk=4, quiet=True)   # the other sweeps' batch shape
    assert explore.run_batch._cache_size() == 1   # two same-shape scenario groups, every value traced
    res = list(csv.DictReader(open(out / "results.csv")))
    assert len(res) == 40 and float(res[21]["beta"]) == pytest.approx(rows[1][1])
