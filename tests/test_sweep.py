"""hapjax.studies.sweep and `hapjax sweep`: parsing, validation, keys, one compile, invariance, resume."""

import csv
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hapjax.engine import cache as executables
from hapjax.engine import classify
from hapjax.engine import kernels as explore
from hapjax.errors import HapjaxError
from hapjax.io.cli import main
from hapjax.io.draw import DRAW
from hapjax.model.settings import PARAMS
from hapjax.studies import sweep

REPO = Path(__file__).resolve().parents[1]


def cli(argv, capsys):
    rc = main(argv)
    err = capsys.readouterr().err
    return rc, err


def files_of(d: Path) -> dict:
    """Every output file (relative path -> bytes), without provenance.json and .chunks/."""
    out = {}
    for p in sorted(d.rglob("*")):
        rel = p.relative_to(d).as_posix()
        if p.is_file() and rel != "provenance.json" and not rel.startswith(".chunks/"):
            out[rel] = p.read_bytes()
    return out


def assert_same_files(a: Path, b: Path):
    fa, fb = files_of(a), files_of(b)
    assert sorted(fa) == sorted(fb)
    for k in fa:
        assert fa[k] == fb[k], f"{k} differs"


# ------------------------------------------------------------------ parsing and validation

def test_parse_values_lists_and_ranges():
    assert sweep.parse_values("noise", "0,0.5,1", "explore") == (0.0, 0.5, 1.0)
    assert sweep.parse_values("noise", "0:1:5", "explore") == (0.0, 0.25, 0.5, 0.75, 1.0)
    assert sweep.parse_values("noise", "0:0.3:4", "explore") == (0.0, 0.1, 0.2, 0.3)
    assert sweep.parse_values("max_touches", "10:20:3", "explore") == (10, 15, 20)
    assert sweep.parse_values("fill", "nearest,prior", "explore") == ("nearest", "prior")
    assert sweep.parse_values("samples", [1, 5], "confusion") == (1, 5)
    assert sweep.parse_values("beta", 9, "explore") == (9.0,)
    assert sweep.parse_values("alpha", "1:1:1", "explore") == (1.0,)


@pytest.mark.parametrize("name,raw,study,needle", [
    ("nosuch", "1", "explore", "unknown parameter 'nosuch'"),
    ("samples", "1", "explore", "does not apply to the explore study"),
    ("alpha", "1.1", "confusion", "does not apply to the confusion study"),
    ("noise", "abc", "explore", "noise='abc' is not a number"),
    ("noise", "-0.1", "explore", "noise='-0.1' is out of range"),
    ("beta_I_a", "0", "explore", "beta_I_a='0' is out of range (allowed: a number in (0, inf]"),
    ("beta_S_b", "-1", "explore", "beta_S_b='-1' is out of range"),
    ("stop_coverage", "0", "explore", "stop_coverage='0' is out of range"),
    ("stop_coverage", "1.5", "explore", "(allowed: a number in (0, 1])"),
    ("alpha", "0.9", "explore", "alpha='0.9' is out of range"),
    ("max_touches", "2.5", "explore", "max_touches='2.5' is not an integer"),
    ("fill", "nope", "explore", "fill='nope' is not allowed"),
    ("fill", "a:b:2", "explore", "needs a numeric parameter"),
    ("noise", "0:1", "explore", "a range is start:stop:num"),
    ("noise", "0:1:x", "explore", "must be an integer ≥ 1"),
    ("noise", "0.1,0.1", "explore", "given twice"),
    ("noise", "0,,1", "explore", "empty value"),
    ("noise", "inf", "explore", "not finite"),
])
def test_bad_values(name, raw, study, needle):
    with pytest.raises(HapjaxError) as e:
        sweep.parse_values(name, raw, study)
    assert needle in str(e.value)
    assert "\n" not in str(e.value)


@pytest.mark.parametrize("argv,needle", [
    (["--set", "nosuch=1"], "unknown parameter 'nosuch'"),
    (["--set", "beta_U_a=0,1"], "beta_U_a='0' is out of range"),
    (["--set", "noise=-1"], "noise='-1' is out of range"),
    (["--set", "stop_coverage=1.2"], "stop_coverage='1.2' is out of range"),
    (["--set", "noise"], "must be NAME=v1,v2"),
    (["--set", "noise=0", "--set", "noise=1"], "set twice"),
    (["--trials", "0"], "trials='0' is out of range"),
    (["--trials", "x"], "trials='x' is not an integer"),
    (["--seed", "-3"], "seed='-3' is out of range"),
    (["--chunk", "0"], "chunk='0' is out of range"),
    (["--study", "nope"], "study='nope' is not a study (allowed: explore, confusion)"),
    (["--scenario", "IV"], "scenario 'IV': not a built-in scenario"),
    (["--materials", "/nonexistent/m.yaml"], "cannot be read"),
    (["--study", "confusion", "--scenario", "I"], "takes no scenario"),
])
def test_cli_bad_input_one_line_exit_2_nothing_written(argv, needle, tmp_path, capsys):
    out = tmp_path / "out"
    base = {"--study": "explore", "--trials": "2", "--out": str(out)}
    args = ["sweep"]
    for k, v in base.items():
        if k not in argv:
            args += [k, v]
    rc, err = cli(args + argv + ["--quiet"], capsys)
    assert rc == 2
    assert needle in err, err
    assert err.count("\n") == 1 and err.startswith("hapjax: error:")
    assert not out.exists()


def test_cli_bad_yaml_scenario_file(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("shape: [30, 60\n")
    rc, err = cli(["sweep", "--study", "explore", "--trials", "1", "--scenario", str(bad),
                   "--out", str(tmp_path / "o")], capsys)
    assert rc == 2 and "unreadable YAML" in err and not (tmp_path / "o").exists()


def test_list_params(capsys):
    assert main(["sweep", "--list-params"]) == 0
    text = capsys.readouterr().out
    lines = text.splitlines()
    assert max(map(len, lines)) <= 100                  # readable in a 100-column terminal
    for name, p in PARAMS.items():
        i = next(i for i, ln in enumerate(lines) if ln.startswith(name + " "))
        assert ",".join(p.studies) in lines[i]
        block = []
        for ln in lines[i + 1:]:
            if not ln.startswith(" "):
                break
            block.append(ln.strip())
        assert p.allowed() in " ".join(block) and p.doc in " ".join(block)
    assert "confusion: 0.5" in text


# ------------------------------------------------------------------ layout and keys

def test_setting_order_groups_and_horizon():
    spec = sweep.make_spec("explore", 3, [("fill", "nearest,prior"), ("noise", "0,1"),
                                          ("max_touches", "5,9")], scenarios=["I", "II"])
    plan = sweep.plan_sweep(spec, chunk=4, n_devices=2)
    assert plan.n_settings == 2 * 2 * 2 * 2
    s = plan.settings
    assert s[0] == {"scenario": 0, "fill": "nearest", "noise": 0.0, "max_touches": 5}
    assert s[1]["max_touches"] == 9 and s[2]["noise"] == 1.0 and s[4]["fill"] == "prior"
    assert s[8]["scenario"] == 1
    assert plan.horizon == 9
    assert [g.key for g in plan.groups] == [(0, "nearest", "first", "pi_tar"), (0, "prior", "first", "pi_tar"),
                                            (1, "nearest", "first", "pi_tar"), (1, "prior", "first", "pi_tar")]
    assert all(len(g.settings) == 4 for g in plan.groups)
    # 4 settings × 3 trials = 12 items per group, chunks of 4, padded shape 4
    assert len(plan.chunks) == 4 * 3 and plan.pad == 4
    assert plan.values["max_touches"].dtype == np.int32
    assert plan.config["order"] == ["scenario", "fill", "noise", "max_touches"]


def test_padding_to_device_multiple():
    spec = sweep.make_spec("explore", 5, [("noise", "0,1")])
    plan = sweep.plan_sweep(spec, chunk=3, n_devices=2)
    assert plan.chunk == 3 and plan.pad == 4
    assert [c[1:] for c in plan.chunks] == [(0, 3), (3, 6), (6, 9), (9, 10)]
    seg = sweep.setting_segments(plan, 1)          # items 5..9
    assert seg == [(1, 2, 3), (2, 0, 3), (3, 0, 1)]


def test_keys_follow_the_documented_convention():
    s = np.array([0, 3, 3, 7])
    t = np.array([5, 0, 2, 9])
    got = jax.random.key_data(sweep._keys2(11, s, t))
    for i in range(4):
        ref = jax.random.key_data(explore.trial_keys(11, [int(t[i])], int(s[i])))[0]
        np.testing.assert_array_equal(got[i], ref)
    m = np.array([1, 0, 9, 4])
    got3 = jax.random.key_data(sweep._keys3(11, s, m, t))
    f = jax.random.fold_in
    for i in range(4):
        ref = f(f(f(jax.random.key(11), int(s[i])), int(m[i])), int(t[i]))
        np.testing.assert_array_equal(got3[i], jax.random.key_data(ref))


def test_moments_do_not_depend_on_segmentation():
    x = np.random.default_rng(0).random(1000).astype(np.float32) * 100
    a, b = sweep.Moments(), sweep.Moments()
    a.add(x)
    for lo in range(0, 1000, 37):
        b.add(x[lo:lo + 37])
    assert (a.mean(), a.std(), a.interval()) == (b.mean(), b.std(), b.interval())
    assert math.isclose(a.mean(), float(np.mean(x.astype(np.float64))), rel_tol=1e-12)
    assert math.isclose(a.std(), float(np.std(x.astype(np.float64), ddof=1)), rel_tol=1e-9)


def test_wilson():
    lo, hi = sweep.wilson(0, 10)
    assert lo == 0.0 and 0.25 < hi < 0.35
    lo, hi = sweep.wilson(10, 10)
    assert hi == 1.0
    lo, hi = sweep.wilson(50, 100)
    assert math.isclose(lo + hi, 1.0) and math.isclose(hi - lo, 2 * 0.0960, abs_tol=2e-3)


# ------------------------------------------------------------------ one compile, invariance

def test_hundred_value_sweep_compiles_once(tmp_path):
    # the kernel's own jit cache, emptied: the sweep adds one entry per trace (its program comes
    # from the session's XLA cache when another small sweep of this shape compiled it first);
    # hapjax's executable cache off, so that the kernel is traced here
    explore.run_batch.clear_cache()
    # two scenarios of the same shape: two groups, still one compile
    spec = sweep.make_spec("explore", 1, [("noise", "0:1:100"), ("max_touches", "12")],
                           scenarios=["I", "II"])
    # chunks of 4: the batch shape (and compiled kernel) of the other small sweeps
    plan = sweep.plan_sweep(spec, chunk=4)
    assert plan.n_settings == 200 and len(plan.groups) == 2 and len(plan.chunks) == 50
    with executables.off():
        out = sweep.run_sweep(spec, tmp_path / "s", chunk=4, quiet=True)
    assert explore.run_batch._cache_size() == 1
    rows = list(csv.DictReader(open(out / "results.csv")))
    assert len(rows) == 200 and rows[99]["noise"] == "1.0" and rows[100]["scenario"] == "II"
    assert len(list((out / "trials").iterdir())) == 200


def _small(chunk, out):
    # horizon 12 and a chunk shape of 4 on two devices: the same compile as the fuzz test
    spec = sweep.make_spec("explore", 5, [("noise", "0,0.6"), ("max_touches", "7,12")],
                           scenarios=["I", "III"])
    return sweep.run_sweep(spec, out, chunk=chunk, quiet=True, draw=DRAW)


def test_results_identical_for_any_chunk(tmp_path):
    a = _small(3, tmp_path / "a")          # chunk boundaries 0,3,6,… (padded to 4)
    b = _small(4, tmp_path / "b")          # 0,4,8,…
    assert_same_files(a, b)
    rows = list(csv.DictReader(open(a / "results.csv")))
    assert len(rows) == 8
    assert [r["max_touches"] for r in rows[:2]] == ["7", "12"]
    assert [r["scenario"] for r in rows] == ["I"] * 4 + ["III"] * 4
    trial = list(csv.DictReader(open(a / "trials" / "setting_0000.csv")))
    assert list(trial[0]) == ["setting", "noise", "max_touches"] + list(sweep.EXPLORE_COLUMNS)
    assert {(r["setting"], r["noise"], r["max_touches"]) for r in trial} == {("0", rows[0]["noise"], "7")}
    assert [int(r["trial"]) for r in trial] == [0, 1, 2, 3, 4]
    assert all(int(r["l"]) <= 7 for r in trial)
    assert not (a / "line.png").exists() and (a / "heatmap.png").exists()  # noise × max_touches
    cfg = (a / "config.yaml").read_text()
    assert "fold_in(fold_in(key(seed), 0), trial)" in cfg and "streams: common" in cfg
    prov = json.loads((a / "provenance.json").read_text())
    assert {"seed", "hapjax", "jax", "git_commit", "wall_time_s"} <= set(prov)


def test_rerun_same_command_and_changed_command(tmp_path, capsys):
    out = tmp_path / "r"
    argv = ["sweep", "--study", "explore", "--trials", "2", "--set", "max_touches=12",
            "--set", "noise=0,0.5", "--quiet", "--out", str(out)]
    assert main(argv) == 0
    first = files_of(out)
    chunk0 = (out / ".chunks" / "chunk_000000.npy").stat().st_mtime_ns
    assert main(argv) == 0                          # complete: nothing recomputed
    assert (out / ".chunks" / "chunk_000000.npy").stat().st_mtime_ns == chunk0
    assert files_of(out) == first
    changed = [a if a != "noise=0,0.5" else "noise=0,0.4" for a in argv]
    rc, err = cli(changed, capsys)
    assert rc == 2 and "different config" in err and "--force" in err
    assert files_of(out) == first
    assert main(changed + ["--overwrite"]) == 0
    assert "0.4" in (out / "results.csv").read_text()


# ------------------------------------------------------------------ subprocesses: devices, kill -9

@pytest.fixture(scope="module", autouse=True)
def _compile_cache(tmp_path_factory):
    """One persistent XLA cache for the subprocesses of this module (they share compiles)."""
    global _CACHE
    _CACHE = str(tmp_path_factory.mktemp("xla_cache"))
    yield


_CACHE = None


def _env(devices):
    env = dict(os.environ)
    if _CACHE:
        env["JAX_COMPILATION_CACHE_DIR"] = _CACHE
        env["JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS"] = "0"
    env["XLA_FLAGS"] = f"--xla_force_host_platform_device_count={devices}"
    env["JAX_PLATFORMS"] = "cpu"
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    return env


# fill=prior never covers the benchmark, so every trial runs all its touches: slow enough to
# be killed between chunks.
SLOW = ["sweep", "--study", "explore", "--trials", "12", "--set", "fill=prior",
        "--set", "noise=0,0.3", "--set", "max_touches=60", "--quiet"]


def test_fewer_devices_than_local(tmp_path):
    """n_devices below the local count: the chunk is padded for, and sharded over, that many
    (a plan for 1 device used to be run on a mesh of all of them and fail on an odd chunk);
    the files are those of the default run."""
    spec = sweep.make_spec("explore", 5, [("noise", "0,0.6"), ("max_touches", "7,12")],
                           scenarios=["I", "III"])
    plan = sweep.plan_sweep(spec, chunk=3, n_devices=1)
    assert plan.pad == 3 and plan.n_devices == 1
    one = sweep.run_sweep(spec, tmp_path / "one", chunk=3, quiet=True, n_devices=1, draw=DRAW)
    assert_same_files(_small(3, tmp_path / "all"), one)
    with pytest.raises(HapjaxError, match="n_devices"):
        sweep.plan_sweep(spec, chunk=3, n_devices=jax.local_device_count() + 1)


def _run(argv, devices, **kw):
    return subprocess.run([sys.executable, "-m", "hapjax.io.cli", *argv], env=_env(devices),
                          capture_output=True, text=True, timeout=300, **kw)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("ref") / "out"
    r = _run(SLOW + ["--chunk", "2", "--out", str(out)], devices=2)
    assert r.returncode == 0, r.stderr
    return out


# two fresh processes; n_devices=1 against the default's two runs in-process
# (test_fewer_devices_than_local)
@pytest.mark.slow
def test_one_or_two_devices_give_identical_files(reference, tmp_path):
    out = tmp_path / "one"
    r = _run(SLOW + ["--chunk", "5", "--out", str(out)], devices=1)
    assert r.returncode == 0, r.stderr
    assert json.loads((out / "provenance.json").read_text())["devices"] == 1
    assert json.loads((reference / "provenance.json").read_text())["devices"] == 2
    assert_same_files(reference, out)


@pytest.mark.slow   # resume is also tested without a kill: test_rerun_same_command_and_changed_command, test_edges.py ENOSPC
def test_kill_9_then_resume_gives_identical_files(reference, tmp_path):
    out = tmp_path / "killed"
    argv = SLOW + ["--chunk", "2", "--out", str(out)]
    proc = subprocess.Popen([sys.executable, "-m", "hapjax.io.cli", *argv], env=_env(2),
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    first = out / ".chunks" / "chunk_000000.npy"
    deadline = time.time() + 240
    while not first.exists() and proc.poll() is None and time.time() < deadline:
        time.sleep(0.002)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert proc.returncode == -signal.SIGKILL, proc.stderr.read()
    # killed mid-way: chunk 0 is on disk (listed in the manifest or not yet), the run unfinished
    man = json.loads((out / ".chunks" / "manifest.json").read_text())
    assert first.exists() and len(man["done"]) < man["n_chunks"], man
    assert not (out / "results.csv").exists()
    r = _run(argv, devices=2)
    assert r.returncode == 0, r.stderr
    man = json.loads((out / ".chunks" / "manifest.json").read_text())
    assert man["done"] == list(range(man["n_chunks"]))
    assert not list((out / ".chunks").glob("*.tmp")) and not list(out.rglob(".*.tmp"))
    assert_same_files(reference, out)


# ------------------------------------------------------------------ confusion

def test_confusion_sweep(tmp_path):

    spec = sweep.make_spec("confusion", 6, [("noise", "0,0.5"), ("samples", "1,3")])
    a = sweep.run_sweep(spec, tmp_path / "a", chunk=7, quiet=True)
    b = sweep.run_sweep(spec, tmp_path / "b", chunk=64, quiet=True)
    assert_same_files(a, b)
    rows = list(csv.DictReader(open(a / "results.csv")))
    assert [r["samples"] for r in rows] == ["1", "3", "1", "3"]
    assert rows[0]["rate_2"] == "" and rows[1]["rate_3"] != ""
    assert all(rows[i]["rate"] == rows[i][f"rate_{rows[i]['samples']}"] for i in range(4))
    for r in rows:
        assert int(r["decisions"]) == 60 and 0 <= float(r["rate_lo"]) <= float(r["rate"]) <= float(r["rate_hi"]) <= 1
    trials = list(csv.reader(open(a / "trials" / "setting_0003.csv")))
    assert trials[0][-5:] == ["material", "trial", "decided_1", "decided_2", "decided_3"]
    assert trials[0][0] == "setting" and {tuple(r[:trials[0].index("material")]) for r in trials[1:]} == {
        ("3",) + tuple(rows[3][n] for n in trials[0][1:trials[0].index("material")])}
    trials = [r[trials[0].index("material"):] for r in trials]
    assert len(trials) == 61
    # the documented key (common streams: stream 0 for every setting) and the compiled sample
    # count: setting 3 (λ=0.5, 3 samples), material 8
    f = jax.random.fold_in
    keys = jnp.stack([f(f(f(jax.random.key(0), 0), 7), t) for t in range(6)])
    dec = classify.classify_batch(spec_table(), jnp.full(6, 7, jnp.int32),
                                   jnp.full(6, 0.5, jnp.float32), keys, 3)
    mine = [r for r in trials[1:] if r[0] == "8"]
    assert [[int(x) - 1 for x in r[2:]] for r in mine] == np.asarray(dec).tolist()


def spec_table():
    from hapjax.model.materials import load_table

    return load_table()


# ------------------------------------------------------------------ fuzz

from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st


def _finite_fields(path):
    for row in csv.DictReader(open(path)):
        for k, v in row.items():
            if v in ("", "I", "II", "III", "nearest", "prior", "first", "random"):
                continue
            x = float(v)
            assert math.isfinite(x), (path, k, v)
            yield k, x


POS = st.floats(0.05, 20, allow_nan=False)


@settings(max_examples=5, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(noise=st.floats(0, 2), alpha=st.floats(1.0, 3.0), beta=st.floats(1.01, 30),
       bia=POS, bib=POS, bua=POS, bub=POS, bsa=POS, bsb=POS,
       cov=st.floats(0.01, 1.0), mt=st.integers(1, 12), fill=st.sampled_from(["nearest", "prior"]),
       scen=st.sampled_from(["I", "II", "III"]))
def test_fuzz_valid_settings_give_finite_outputs(tmp_path_factory, noise, alpha, beta, bia, bib,
                                                 bua, bub, bsa, bsb, cov, mt, fill, scen):
    vals = dict(noise=noise, alpha=alpha, beta=beta, beta_I_a=bia, beta_I_b=bib, beta_U_a=bua,
                beta_U_b=bub, beta_S_a=bsa, beta_S_b=bsb, stop_coverage=cov, max_touches=mt,
                fill=fill)
    spec = sweep.make_spec("explore", 3, [(k, [v]) for k, v in vals.items()], scenarios=[scen],
                           horizon=12)
    out = sweep.run_sweep(spec, tmp_path_factory.mktemp("fz") / "o", chunk=4, quiet=True)
    res = dict(_finite_fields(out / "results.csv"))
    assert res["gamma_mean"] >= 0 and 1 <= res["l_mean"] <= mt
    for k, x in _finite_fields(out / "trials" / "setting_0000.csv"):
        if k in ("gamma", "gamma_per_l"):
            assert x >= 0
    # every π_tar map of the state after a short trial lies in [0, 1] and the score is finite
    _check_maps(spec, vals, scen)


_trial = jax.jit(explore.trial, static_argnames=("config", "trace"))
_dense_maps = jax.jit(explore.dense_maps, static_argnames=("config",))


def _check_maps(spec, vals, scen):
    from hapjax.model import perception as per
    from hapjax.model.config import ExploreConfig
    from hapjax.model.materials import load_table
    from hapjax.model.params import ExploreParams
    from hapjax.model.scenarios import load_scenario

    table = load_table()
    scenario = load_scenario(scen, table)
    cfg = ExploreConfig(fill=vals["fill"], horizon=12)
    p = ExploreParams(**{k: v for k, v in vals.items() if k != "fill"}).as_arrays()
    key = explore.trial_keys(spec.seed, [0], 0)[0]
    # the path comes from one compiled trial (fill nearest); the maps are read with the drawn fill
    tr = _trial(table, scenario, p, key, ExploreConfig(horizon=12), trace=True)
    V = scenario.materials.size
    loglik = np.zeros((V, table.n), np.float32)
    visit = np.full(V, np.iinfo(np.int32).max, np.int64)
    path, e, c, act = (np.asarray(x) for x in (tr.path, tr.e, tr.c, tr.active))
    for j in np.nonzero(act)[0]:
        loglik[path[j]] += np.asarray(per.log_likelihood(table, e[j], c[j]))
        visit[path[j]] = min(visit[path[j]], j)
    last = int(path[np.nonzero(act)[0][-1]])
    maps = _dense_maps(table, scenario, p, jnp.asarray(loglik), jnp.asarray(visit, jnp.int32),
                       jnp.int32(last), cfg)
    for name, m in zip(("I", "U", "Omega", "S"), maps[:4]):
        m = np.asarray(m)
        assert np.all(np.isfinite(m)) and m.min() >= 0 and m.max() <= 1, name
    assert np.all(np.isfinite(np.asarray(maps[4])))


def test_cli_asks_for_one_cpu_device_per_core(monkeypatch):
    """`hapjax` sets XLA's host device count before JAX starts (here JAX is imported: hide it),
    never over an explicit XLA_FLAGS setting, and HAPJAX_CPU_DEVICES overrides the core count."""
    import sys

    from hapjax.errors import HapjaxError
    from hapjax.io import cli

    monkeypatch.delitem(sys.modules, "jax")
    monkeypatch.setenv("XLA_FLAGS", "--xla_cpu_enable_fast_math=false")
    monkeypatch.setenv("HAPJAX_CPU_DEVICES", "3")
    assert cli.use_every_core() == 3
    assert os.environ["XLA_FLAGS"] == "--xla_cpu_enable_fast_math=false --xla_force_host_platform_device_count=3"
    assert cli.use_every_core() is None                 # already set: left alone
    monkeypatch.setenv("XLA_FLAGS", "")
    monkeypatch.setenv("HAPJAX_CPU_DEVICES", "1")
    assert cli.use_every_core() is None and os.environ["XLA_FLAGS"] == ""
    monkeypatch.setenv("HAPJAX_CPU_DEVICES", "two")
    with pytest.raises(HapjaxError, match="HAPJAX_CPU_DEVICES"):
        cli.use_every_core()
    monkeypatch.setitem(sys.modules, "jax", object())
    monkeypatch.setenv("HAPJAX_CPU_DEVICES", "3")
    assert cli.use_every_core() is None                 # too late once JAX is imported
