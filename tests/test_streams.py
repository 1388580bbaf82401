"""Common random numbers: a setting's trials depend on the seed, the trial index and the setting's
own parameters only — not on where the setting sits in a sweep, nor on what else is swept.
`streams: independent` keeps one stream per setting; provenance records the rule."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from hapjax.engine.streams import KEY_RULE, STREAMS, stream_index
from hapjax.errors import HapjaxError
from hapjax.io.cli import main
from hapjax.model.materials import default_table
from hapjax.studies.confusion import confusion_counts
from hapjax.studies.simulate import simulate
from hapjax.studies.sweep import make_spec, run_sweep

COLS = ("trial", "l", "gamma", "gamma_per_l", "covered")


def _trials(folder, setting):
    rows = list(csv.DictReader(open(folder / "trials" / f"setting_{setting:04d}.csv")))
    return [tuple(r[c] for c in COLS) for r in rows]


def _sweep(tmp_path, name, sets, streams="common", study="explore", trials=3):
    spec = make_spec(study, trials, sets, scenarios=["I"] if study == "explore" else None,
                     outputs=["results", "trials"], streams=streams)
    # explore in chunks of 3 on one device: test_sweep.test_fewer_devices_than_local's kernel
    return run_sweep(spec, tmp_path / name, quiet=True, n_devices=1, chunk=3 if study == "explore" else None)


def test_stream_index():
    assert STREAMS == ("common", "independent")
    assert stream_index("common", np.arange(4)).tolist() == [0, 0, 0, 0]
    assert stream_index("independent", np.arange(4)).tolist() == [0, 1, 2, 3]
    with pytest.raises(HapjaxError, match="streams"):
        stream_index("shared", 1)
    with pytest.raises(HapjaxError, match="streams"):
        make_spec("explore", 2, streams="shared")


def test_a_setting_gives_the_same_trials_wherever_it_sits(tmp_path):
    # σ = 0.5 first beside 0.25, then second beside 0: two sweeps of one batch shape (one compile)
    first = _sweep(tmp_path, "first", [("noise", "0.5,0.25"), ("max_touches", "12")])
    second = _sweep(tmp_path, "second", [("noise", "0,0.5"), ("max_touches", "12")])
    assert _trials(first, 0) == _trials(second, 1)
    assert _trials(second, 0) != _trials(second, 1)          # the parameters still matter
    prov = json.loads((first / "provenance.json").read_text())
    assert KEY_RULE["explore", "common"] in json.dumps(prov)
    # and it is the trials `simulate` gives with the same parameters and seed (in chunks of 3: the same shape)
    run = simulate("I", 6, noise=0.5, max_touches=12, n_devices=1, chunk=3)
    assert [int(x[1]) for x in _trials(first, 0)] == run.l[:3].tolist()


@pytest.mark.slow  # a second sweep compile; the position rule stays in the default run
def test_a_parameter_the_reading_ignores_leaves_the_trials_alone(tmp_path):
    out = _sweep(tmp_path, "u", [("u_sigma", "0.5,1,2"), ("max_touches", "12")])
    assert _trials(out, 0) == _trials(out, 1) == _trials(out, 2)


def test_independent_streams_fold_in_the_setting(tmp_path):
    out = _sweep(tmp_path, "ind", [("u_sigma", "0.5,1"), ("max_touches", "12")], streams="independent")
    assert _trials(out, 0) != _trials(out, 1)
    prov = json.loads((out / "provenance.json").read_text())
    assert KEY_RULE["explore", "independent"] in json.dumps(prov)


def test_confusion_levels_share_their_trials():
    table = default_table()
    one = confusion_counts(table, 60, samples=(1,), noises=(0.5,))
    two = confusion_counts(table, 60, samples=(1,), noises=(0.25, 0.5))
    assert np.array_equal(one[0], two[1])
    ind = confusion_counts(table, 60, samples=(1,), noises=(0.25, 0.5), streams="independent")
    assert np.array_equal(ind[0], two[0]) and not np.array_equal(ind[1], one[0])


def test_confusion_sweep_setting_is_independent_of_its_position(tmp_path):
    a = _sweep(tmp_path, "ca", [("noise", "0.5")], study="confusion", trials=40)
    b = _sweep(tmp_path, "cb", [("noise", "0.25,0.5")], study="confusion", trials=40)
    ra = list(csv.DictReader(open(a / "results.csv")))
    rb = list(csv.DictReader(open(b / "results.csv")))
    assert ra[0]["rate"] == rb[1]["rate"]


def test_cli_streams_flag(tmp_path, capsys):
    rc = main(["sweep", "--study", "explore", "--trials", "4", "--set", "max_touches=12", "--streams",
               "independent", "--quiet", "--out", str(tmp_path / "s")])
    assert rc == 0, capsys.readouterr().err
    assert "streams: independent" in (tmp_path / "s" / "config.yaml").read_text()
    assert json.loads((tmp_path / "s" / "provenance.json").read_text())["streams"] == "independent"
    with pytest.raises(SystemExit) as e:          # argparse's choices: one line, exit 2
        main(["sweep", "--study", "explore", "--trials", "2", "--streams", "nope", "--out", str(tmp_path / "t")])
    assert e.value.code == 2 and "invalid choice" in capsys.readouterr().err
    assert not (tmp_path / "t").exists()
