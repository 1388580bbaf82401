"""Output folders and inputs a researcher can trust: one folder rule for every command, truthful
interrupt messages, one atomic write, and one-line refusals of inputs that used to pass silently."""

import json
import os

import numpy as np
import pytest

from hapjax.engine.runner import RUN_RECORD, atomic_file, claim_folder
from hapjax.errors import HapjaxError
from hapjax.io.cli import enable_compilation_cache, main, use_every_core


def cli(argv, capsys):
    rc = main(argv)
    out, err = capsys.readouterr()
    return rc, out, err


def one_line(rc, err, *needles):
    assert rc == 2, err
    assert err.startswith("hapjax: error: ") and err.count("\n") == 1, err
    for n in needles:
        assert n in err, (n, err)


# ---------------------------------------------------------------------------- the folder rule

def test_claim_folder_same_other_forced(tmp_path):
    out = tmp_path / "run"
    assert claim_folder(out, "explore", {"a": 1}, ["x.csv"]) == "new"
    (out / "x.csv").write_text("old")
    (out / "mine.txt").write_text("not hapjax's")
    assert claim_folder(out, "explore", {"a": 1}, ["x.csv"]) == "same"
    with pytest.raises(HapjaxError, match="other settings.*--force"):
        claim_folder(out, "explore", {"a": 2}, ["x.csv"])
    for force in (False, True):         # another command's folder: never mixed, never replaced
        with pytest.raises(HapjaxError, match="holds a `hapjax explore` run; use another --out$"):
            claim_folder(out, "confusion", {"a": 1}, ["x.csv"], force=force)
    assert (out / "x.csv").read_text() == "old"                    # a refusal writes nothing
    assert claim_folder(out, "explore", {"a": 2}, ["x.csv"], force=True, dry=True) == "replaced"
    assert (out / "x.csv").exists()                                 # a dry claim removes nothing
    assert claim_folder(out, "explore", {"a": 2}, ["x.csv"], force=True) == "replaced"
    assert not (out / "x.csv").exists() and (out / "mine.txt").exists()   # only its own files go
    assert json.loads((out / RUN_RECORD).read_text())["config"] == {"a": 2}
    (out / "x.csv").write_text("again")
    assert claim_folder(out, "explore", {"a": 2}, ["x.csv"], force=True) == "replaced"   # --force: always afresh
    assert not (out / "x.csv").exists()


def test_explore_refuses_a_sweep_folder(tmp_path):
    (tmp_path / ".chunks").mkdir()
    (tmp_path / "config.yaml").write_text("sweep: {}\n")
    with pytest.raises(HapjaxError, match="sweep"):
        claim_folder(tmp_path, "explore", {}, ["trials.csv"], force=True)


def test_sweep_refuses_an_explore_folder(tmp_path):
    from hapjax.engine.runner import ChunkStore

    claim_folder(tmp_path, "explore", {}, ["trials.csv"])
    (tmp_path / "trials.csv").write_text("x")
    with pytest.raises(HapjaxError, match="holds a `hapjax explore` run"):
        ChunkStore(tmp_path, {"a": 1}, n_chunks=1).check(overwrite=True)


def test_claim_folder_refuses_files_of_a_run_without_record(tmp_path):
    (tmp_path / "trace.csv").write_text("from an older run")
    with pytest.raises(HapjaxError, match="trace.csv"):
        claim_folder(tmp_path, "explore", {}, ["trace.csv"])
    assert claim_folder(tmp_path, "bench", {}, ["trace.csv"], adopt=True) == "new"   # bench's suite grows


def test_atomic_file_leaves_the_old_file_on_error(tmp_path):
    p = tmp_path / "f.csv"
    p.write_text("old")
    with pytest.raises(RuntimeError):
        with atomic_file(p, "w") as f:
            f.write("half")
            raise RuntimeError("boom")
    assert p.read_text() == "old" and os.listdir(tmp_path) == ["f.csv"]
    with atomic_file(p, "w") as f:
        f.write("new")
    assert p.read_text() == "new"


def test_explore_into_another_runs_folder(tmp_path, capsys):
    out = tmp_path / "e"
    base = ["explore", "--trials", "4", "--max-touches", "40", "--quiet", "--out", str(out)]   # test_fit's
    rc, _, err = cli(base + ["--scenario", "II", "--trace"], capsys)
    assert rc == 0, err
    assert (out / "trace.csv").exists()
    rc, _, err = cli(base + ["--scenario", "I"], capsys)
    one_line(rc, err, "other settings", "--force")
    rc, _, err = cli(base + ["--scenario", "I", "--force"], capsys)
    assert rc == 0, err
    assert not (out / "trace.csv").exists()         # nothing of the Scenario II run is left
    assert json.loads((out / "summary.json").read_text())["scenario"] == "I"
    summ = json.loads((out / "summary.json").read_text())
    assert 0 <= summ["l"]["ci95"][0] <= summ["l"]["ci95"][1] <= 40
    assert summ["gamma_per_l"]["ci95"][0] >= 0 and 0 <= summ["covered_ci95"][0] <= summ["covered_ci95"][1] <= 1


def test_interrupt_messages_say_what_was_kept(tmp_path, capsys, monkeypatch):
    import hapjax.studies.simulate as sim

    def stop(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(sim, "simulate", stop)
    rc, _, err = cli(["explore", "--scenario", "I", "--out", str(tmp_path / "e")], capsys)
    assert rc == 130 and "cannot resume" in err and "finished chunks" not in err
    assert not (tmp_path / "e").exists()            # "nothing was written" is true


# ---------------------------------------------------------------------------- refusals

@pytest.mark.parametrize("argv", [
    ["explore", "--scenario", "I", "--seed", "-1", "--out", "{tmp}/a"],
    ["confusion", "--seed", "-1", "--out", "{tmp}/b"],
    ["sweep", "--study", "explore", "--trials", "1", "--seed", "-1", "--out", "{tmp}/c"],
    ["reproduce", "--seed", "-1", "--out", "{tmp}/d"],
    ["calibrate", "--seed", "-1", "--out", "{tmp}/t.yaml"],
])
def test_negative_seed_is_refused(argv, tmp_path, capsys):
    rc, _, err = cli([a.format(tmp=tmp_path) for a in argv], capsys)
    one_line(rc, err, "seed")
    assert not any(tmp_path.iterdir())


def test_cpu_devices_zero_is_refused(monkeypatch):
    monkeypatch.delenv("XLA_FLAGS", raising=False)
    monkeypatch.setenv("HAPJAX_CPU_DEVICES", "0")
    import sys

    monkeypatch.delitem(sys.modules, "jax", raising=False)
    with pytest.raises(HapjaxError, match="HAPJAX_CPU_DEVICES='0' must be an integer ≥ 1"):
        use_every_core()


def test_unwritable_cache_is_refused(tmp_path, monkeypatch):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    monkeypatch.setenv("HAPJAX_CACHE", str(blocker / "xla"))      # cannot be created, even by root
    with pytest.raises(HapjaxError, match="HAPJAX_CACHE=.*not a writable folder"):
        enable_compilation_cache()
    monkeypatch.setenv("HAPJAX_CACHE", "off")
    assert enable_compilation_cache() is None


def test_the_api_keeps_compiled_kernels_unless_told_otherwise(tmp_path):
    """`hapjax.simulate`/`sweep`/`reproduce` turn on JAX's persistent cache at their first call
    (`xla_cache.enable_for_api`): in HAPJAX_CACHE's folder; not with HAPJAX_CACHE=off; never over
    a folder the caller gave JAX. A fresh process each (this one has the suite's own folder)."""
    import os
    import subprocess
    import sys

    code = ("import jax, sys\n"
            "if sys.argv[1] != '-': jax.config.update('jax_compilation_cache_dir', sys.argv[1])\n"
            "from hapjax.engine.xla_cache import enable_for_api\n"
            "enable_for_api(); print(jax.config.jax_compilation_cache_dir)")

    def folder(cache, mine="-"):
        env = {k: v for k, v in os.environ.items() if k not in ("HAPJAX_CACHE", "JAX_COMPILATION_CACHE_DIR")}
        env["HAPJAX_CACHE"] = cache
        r = subprocess.run([sys.executable, "-c", code, mine], env=env, capture_output=True, text=True, timeout=120)
        assert r.returncode == 0, r.stderr
        return r.stdout.strip()

    assert folder(str(tmp_path / "c")) == str(tmp_path / "c")
    assert folder("off") == "None"
    assert folder(str(tmp_path / "c"), mine=str(tmp_path / "mine")) == str(tmp_path / "mine")


def test_reversed_range_is_refused(tmp_path, capsys):
    from hapjax.studies.sweep.spec import parse_values

    with pytest.raises(HapjaxError, match="swap them"):
        parse_values("noise", "1:0:3", "explore")
    assert parse_values("noise", "0:1:3", "explore") == (0.0, 0.5, 1.0)
    rc, _, err = cli(["sweep", "--study", "explore", "--trials", "1", "--set", "noise=1:0:3",
                      "--out", str(tmp_path / "s")], capsys)
    one_line(rc, err, "noise='1:0:3'")


def test_text_file_named_npy(tmp_path, capsys):
    bad = tmp_path / "map.npy"
    bad.write_text("1,2,3\n")
    rc, _, err = cli(["explore", "--scenario", str(bad), "--start", "0,0,0", "--task", "M1,M2",
                      "--out", str(tmp_path / "o")], capsys)
    one_line(rc, err, "is not a NumPy .npy file", "numpy.save")
    good = tmp_path / "ok.npy"
    np.save(good, np.ones((3, 3, 1), np.int64))
    from hapjax.model.materials import default_table
    from hapjax.model.scenarios import load_scenario

    with pytest.raises(HapjaxError) as e:          # an .npy that reads: later checks speak
        load_scenario(str(good), default_table(), start="0,0,0", task="M1,M2")
    assert "not a NumPy" not in str(e.value)
