"""The exploration trial: fast vs dense kernel, replay against the NumPy reference, jit/vmap and
chunk invariance, the stop rule, and the paper's Γ/l claim.

Compiling a trial kernel takes seconds, so every test reuses a few module-scoped runs. The three
built-in scenarios are renamed to one name ('name' is a static field of Scenario: with one name,
the same shape and the same config they share one compiled kernel).
"""

from __future__ import annotations

import csv
import dataclasses
import io
from pathlib import Path

import jax
import numpy as np
import pytest
import reference as R

from hapjax.engine.kernels import trial, trial_keys, unflatten
from hapjax.errors import HapjaxError
from hapjax.io import cli
from hapjax.model.config import ExploreConfig
from hapjax.model.materials import default_table
from hapjax.model.params import ExploreParams
from hapjax.model.scenarios import builtin_scenarios
from hapjax.studies.simulate import simulate

NAMES = ("I", "II", "III")
FILLS = ("nearest", "prior")
H = 40              # touch limit of the kernel/replay tests
B = 4               # trials per fast run
B_DENSE = {"nearest": 2, "prior": B}   # trials per dense run ('nearest' dense is O(V²) a touch)
SHARED = "kt"       # the one scenario name every run here uses
TOL = 1e-4          # replay: the chosen voxel's reference score must be within TOL of the max


@pytest.fixture(scope="module")
def table():
    return default_table()


@pytest.fixture(scope="module")
def scenarios(table):
    return {n: dataclasses.replace(sc, name=SHARED) for n, sc in builtin_scenarios(table).items()}


class Runs:
    """Lazily computed, cached `simulate` runs keyed by their settings."""

    def __init__(self, table, scenarios):
        self.table, self.scenarios, self.cache = table, scenarios, {}

    def get(self, name, fill, kernel="fast", trials=B, chunk=None, max_touches=H, tie="first", noise=None):
        k = (name, fill, kernel, trials, chunk, max_touches, tie, noise)
        if k not in self.cache:
            self.cache[k] = simulate(self.scenarios[name], trials, table=self.table, fill=fill, tie=tie,
                                     noise=noise, max_touches=max_touches, chunk=chunk or trials,
                                     trace=True, kernel=kernel, n_devices=1)
        return self.cache[k]


@pytest.fixture(scope="module")
def runs(table, scenarios):
    return Runs(table, scenarios)


def table_arrays(table):
    return table.as_numpy()


def ref_scenario(sc):
    m = np.asarray(sc.materials)
    a, b = (int(t) for t in sc.task)
    return m, (a, b), R.benchmark(m, a, b)


# ---------------------------------------------------------------- (1) fast vs dense kernel
def assert_same_trials(fast, dense, n, what):
    """Touch for touch over the active touches: voxels, samples, l, Γ, covered."""
    for i in range(n):
        l = int(dense.l[i])
        assert int(fast.l[i]) == l, (what, i, int(fast.l[i]), l)
        np.testing.assert_array_equal(fast.active[i], dense.active[i], err_msg=f"{what} trial {i}: active")
        d = np.flatnonzero(np.any(fast.path[i, :l] != dense.path[i, :l], axis=-1))
        assert d.size == 0, (f"{what} trial {i}: first different touch {d[0]}: fast {fast.path[i, d[0]].tolist()}, "
                             f"dense {dense.path[i, d[0]].tolist()}")
        np.testing.assert_array_equal(fast.e[i, :l], dense.e[i, :l])
        np.testing.assert_array_equal(fast.c[i, :l], dense.c[i, :l])
        assert float(fast.gamma[i]) == pytest.approx(float(dense.gamma[i]), rel=1e-6, abs=1e-6), (what, i)
        assert bool(fast.covered[i]) == bool(dense.covered[i]), (what, i)


# 'prior' against the dense kernel under -m slow: by default its trials are replayed against the
# NumPy reference (below), and the window kernel meets the dense kernel under 'nearest'
@pytest.mark.parametrize("fill", ["nearest", pytest.param("prior", marks=pytest.mark.slow)])
@pytest.mark.parametrize("name", NAMES)
def test_fast_equals_dense(runs, name, fill):
    fast = runs.get(name, fill, "fast")
    dense = runs.get(name, fill, "dense", trials=B_DENSE[fill])
    assert_same_trials(fast, dense, B_DENSE[fill], f"{name}/{fill}")


def test_fast_equals_dense_random_ties_noise(runs):
    n = B_DENSE["nearest"]
    fast = runs.get("III", "nearest", "fast", trials=n, tie="random", noise=0.5)
    dense = runs.get("III", "nearest", "dense", trials=n, tie="random", noise=0.5)
    assert_same_trials(fast, dense, n, "III/nearest/random/noise0.5")


# ---------------------------------------------------------------- (2) replay with the reference
def replay(table, sc, path, e, c, l, fill, params=None, tol=TOL):
    """Check every touch j ≥ 1 against the reference score from the history up to j − 1.

    Returns (n_checked, n_argmax_differs, worst_gap, failures) where a failure is a touch whose
    reference score is more than TOL below the reference maximum.
    """
    m, task, _ = ref_scenario(sc)
    shape = m.shape
    t = table_arrays(table)
    V, N = m.size, len(t["mu_E"])
    loglik = np.zeros((V, N))
    visit = np.full(V, -1, np.int64)
    flat = [int(np.ravel_multi_index(tuple(p), shape)) for p in path[:l]]
    n = differs = 0
    worst = 0.0
    failures = []
    for j in range(l):
        v = flat[j]
        if j >= 1:
            sc_ref = R.maps(loglik, visit, flat[j - 1], shape, task, params, fill)["score"]
            gap = float(sc_ref.max() - sc_ref[v])
            worst = max(worst, gap)
            n += 1
            if R.argmax_first(sc_ref) != v:
                differs += 1
            if gap > tol:
                failures.append((j, tuple(path[j]), gap, tuple(np.unravel_index(R.argmax_first(sc_ref), shape))))
        loglik[v] += R.log_likelihood(t, e[j], c[j])
        if visit[v] < 0:
            visit[v] = j
    return n, differs, worst, failures


@pytest.mark.parametrize("fill", FILLS)
@pytest.mark.parametrize("name", NAMES)
def test_replay_against_reference(runs, table, scenarios, name, fill, record_property):
    run = runs.get(name, fill, "fast")
    sc = scenarios[name]
    _, _, bench = ref_scenario(sc)
    tot = dif = 0
    worst = 0.0
    for i in range(run.n):
        l = int(run.l[i])
        n, differs, w, failures = replay(table, sc, run.path[i], run.e[i], run.c[i], l, fill)
        assert not failures, f"{name}/{fill} trial {i}: touches off the reference argmax (j, voxel, gap, ref argmax): {failures[:5]}"
        tot, dif, worst = tot + n, dif + differs, max(worst, w)
        g, gl = R.gamma(run.path[i, :l], bench)
        assert float(run.gamma[i]) == pytest.approx(g, rel=1e-4, abs=1e-4)
        assert float(run.gamma_per_l[i]) == pytest.approx(gl, rel=1e-4, abs=1e-4)
    record_property("replay", f"{name}/{fill}: {dif}/{tot} touches where the reference argmax differs (near ties), "
                              f"worst gap {worst:.3g}")
    print(f"replay {name}/{fill}: reference argmax differs at {dif}/{tot} touches, worst gap {worst:.3g}")


def test_replay_discriminates(runs, table, scenarios):
    """The replay check is not vacuous: the other reading, or one moved touch, is caught."""
    run = runs.get("II", "nearest", "fast")
    sc = scenarios["II"]
    l = int(run.l[0])
    assert replay(table, sc, run.path[0], run.e[0], run.c[0], l, "prior")[3]
    moved = run.path[0].copy()
    moved[5] = moved[5] + np.array([0, 3, 0])
    assert any(f[0] in (5, 6) for f in replay(table, sc, moved, run.e[0], run.c[0], l, "nearest")[3])


@pytest.mark.parametrize("fill", FILLS)
def test_numpy_trial_replays_path(runs, table, scenarios, fill, record_property):
    """The full reference loop, fed the trace's samples, retraces the kernel's path (Scenario II).

    A float64 replay can leave a float32 trace at a mathematically exact tie that rounding broke
    away from the lowest index (seen before Ω was put on a 2^-20 grid: II/prior trial 0, touch 1,
    the four face neighbours of the start tie exactly, float32 S along y exceeded S along x by one
    ulp, and the kernels went to (28, 30, 0), not (27, 31, 0)). With `follow`, ties within TOL
    follow the trace; how many did is recorded.
    """
    run = runs.get("II", fill, "fast")
    sc = scenarios["II"]
    m, task, _ = ref_scenario(sc)
    params = ExploreParams(max_touches=H)
    follows = 0
    for i in range(2):
        l = int(run.l[i])
        ref = R.numpy_trial(table_arrays(table), m, np.asarray(sc.start), task, params, fill,
                            np.stack([run.e[i, :l], run.c[i, :l]], axis=-1), follow=run.path[i, :l], tie_tol=TOL)
        k = min(ref["l"], l)
        d = np.flatnonzero(np.any(ref["path"][:k] != run.path[i, :k], axis=-1))
        assert d.size == 0 and ref["l"] == l, (
            f"II/{fill} trial {i}: reference path leaves the kernel's at touch {d[:1]} (l {ref['l']} vs {l})")
        assert ref["gamma"] == pytest.approx(float(run.gamma[i]), rel=1e-4, abs=1e-4)
        assert ref["covered"] == bool(run.covered[i])
        follows += ref["tie_follows"]
    record_property("tie_follows", follows)
    print(f"numpy_trial II/{fill}: followed the trace at {follows} tie(s) of the reference")


def test_cli_trace_csv_replays(runs, table, scenarios, tmp_path, capsys):
    """`hapjax explore --trace` writes the same touches as `simulate`; they replay with the reference."""
    src = Path(__file__).resolve().parents[1] / "hapjax" / "data" / "scenarios" / "II.yaml"
    yml = tmp_path / "II.yaml"
    yml.write_text(src.read_text().replace("name: II", f"name: {SHARED}"))   # share the compiled kernel
    mats = tmp_path / "materials.csv"
    mats.write_text(table.to_csv())          # the very table of the runs fixture
    out = tmp_path / "out"
    rc = cli.main(["explore", "--scenario", str(yml), "--materials", str(mats), "--trials", str(B), "--chunk", str(B), "--max-touches",
                   str(H), "--fill", "nearest", "--trace", "--quiet", "--out", str(out)])
    assert rc == 0, capsys.readouterr().err
    rows = list(csv.DictReader(io.StringIO((out / "trace.csv").read_text())))
    trials = list(csv.DictReader(io.StringIO((out / "trials.csv").read_text())))
    run = runs.get("II", "nearest", "fast")
    sc = scenarios["II"]
    _, _, bench = ref_scenario(sc)
    for i in range(B):
        tr = [r for r in rows if int(r["trial"]) == i]
        l = int(trials[i]["l"])
        assert [int(r["touch"]) for r in tr] == list(range(l)) and l == int(run.l[i])
        path = np.array([[int(r["x"]), int(r["y"]), int(r["z"])] for r in tr])
        e = np.array([float(r["e"]) for r in tr])
        c = np.array([float(r["c"]) for r in tr])
        np.testing.assert_array_equal(path, run.path[i, :l])
        np.testing.assert_array_equal(e, run.e[i, :l].astype(np.float64))
        np.testing.assert_array_equal(c, run.c[i, :l].astype(np.float64))
        _, _, _, failures = replay(table, sc, path, e, c, l, "nearest")
        assert not failures, failures[:5]
        assert float(trials[i]["gamma"]) == pytest.approx(R.gamma(path, bench)[0], rel=1e-4, abs=1e-4)


# ---------------------------------------------------------------- (3) jit / vmap / chunk invariance
FIELDS = ("l", "gamma", "gamma_per_l", "covered", "path", "e", "c", "active")


def test_batch_equals_single_trials(runs, table, scenarios):
    """run_batch's B trials (simulate, kernel='fast') equal `explore.trial` run alone, unbatched."""
    run = runs.get("II", "nearest", "fast")
    sc = scenarios["II"]
    one = jax.jit(lambda k: trial(table, sc, ExploreParams(max_touches=H).as_arrays(), k,
                                  ExploreConfig(fill="nearest", horizon=H), trace=True))
    keys = trial_keys(0, np.arange(B))
    for i in range(B):
        r = jax.tree_util.tree_map(np.asarray, one(keys[i]))
        for f in ("l", "gamma", "gamma_per_l", "covered", "e", "c", "active"):
            np.testing.assert_array_equal(getattr(r, f), getattr(run, f)[i], err_msg=f"trial {i}: {f}")
        np.testing.assert_array_equal(np.asarray(unflatten(r.path, sc.shape)), run.path[i], err_msg=f"trial {i}: path")


def test_chunk_size_and_device_count_invariance(runs, paper_runs):
    """10 trials in chunks of 4 on one device (the last chunk padded) give the arrays of the paper
    runs' first 10 trials, run in one chunk of 32 sharded over two devices (conftest). (Chunks of
    4 to 100 touches: the compiled kernel test_numerics' issue-24 replay loads.)"""
    assert jax.local_device_count() == 2
    a = runs.get("II", "nearest", "fast", trials=10, chunk=4, max_touches=100)
    for f in FIELDS:
        np.testing.assert_array_equal(getattr(a, f), getattr(paper_runs["II"], f)[:10], err_msg=f)
    np.testing.assert_array_equal(a.trial_ids, np.arange(10))
    with pytest.raises(HapjaxError, match="n_devices"):
        simulate(runs.scenarios["II"], 2, table=runs.table, n_devices=3)


@pytest.mark.parametrize("name", NAMES)
def test_horizon_only_truncates(runs, paper_runs, name):
    """max_touches=40 runs are the first touches of the max_touches=100 runs of the same trials."""
    short, long = runs.get(name, "nearest"), paper_runs[name]
    for i in range(B):
        l = int(short.l[i])
        np.testing.assert_array_equal(short.path[i, :l], long.path[i, :l])
        np.testing.assert_array_equal(short.e[i, :l], long.e[i, :l])
        if short.covered[i]:
            assert int(long.l[i]) == l
        else:
            assert l == H and int(long.l[i]) >= H


def test_trial_keys_are_chunk_free():
    k = trial_keys(5, np.arange(10), setting=2)
    k2 = trial_keys(5, np.arange(4, 7), setting=2)
    np.testing.assert_array_equal(jax.random.key_data(k[4:7]), jax.random.key_data(k2))
    assert not np.array_equal(jax.random.key_data(trial_keys(5, [0], 1)), jax.random.key_data(trial_keys(5, [0], 2)))


# ---------------------------------------------------------------- (5) the paper's claim, (4) stop rule
N_STAT = 64


@pytest.fixture(scope="module")
def paper_runs(table, scenarios):
    """64 trials per scenario with the paper's settings (default reading, 100 touches)."""
    # chunk 32 on two devices: the compiled kernel of test_reproduce's quick run
    return {n: simulate(scenarios[n], N_STAT, table=table, fill="nearest", max_touches=100, chunk=32,
                        trace=True) for n in NAMES}


def check_stop_rule(run, sc, max_touches):
    _, _, bench = ref_scenario(sc)
    stop = float(ExploreParams().stop_coverage)
    for i in range(run.n):
        l = int(run.l[i])
        assert 1 <= l <= max_touches
        assert run.active[i, :l].all() and not run.active[i, l:].any()
        path = run.path[i, :l]
        cov = R.coverage(path, bench)
        if run.covered[i]:
            assert cov >= stop, (i, l, cov)
            assert R.coverage(path[:-1], bench) < stop, (i, l, "covered one touch earlier")
        else:
            assert l == max_touches and cov < stop, (i, l, cov)
        assert R.stops_after(path, bench, stop, max_touches) == l


@pytest.mark.parametrize("name", NAMES)
def test_stop_rule(paper_runs, runs, scenarios, name):
    check_stop_rule(paper_runs[name], scenarios[name], 100)
    check_stop_rule(runs.get(name, "nearest"), scenarios[name], H)
    check_stop_rule(runs.get(name, "prior"), scenarios[name], H)


def test_start_voxel_and_first_touch(runs, scenarios):
    for name in NAMES:
        run = runs.get(name, "nearest")
        np.testing.assert_array_equal(run.path[:, 0], np.broadcast_to(np.asarray(scenarios[name].start), (B, 3)))


@pytest.mark.parametrize("name", NAMES)
def test_paper_claim_gamma_per_l_below_1cm(paper_runs, scenarios, name, record_property):
    """Paper (Table II): Γ/l well under 1 cm on all three scenarios, with the default reading."""
    run = paper_runs[name]
    _, _, bench = ref_scenario(scenarios[name])
    for i in range(0, run.n, 8):        # spot-check Γ against the reference
        g, _ = R.gamma(run.path[i, :int(run.l[i])], bench)
        assert float(run.gamma[i]) == pytest.approx(g, rel=1e-4, abs=1e-4)
    s = run.summary()
    msg = (f"{name}: Γ/l = {s['gamma_per_l']['mean']:.3f} ± {s['gamma_per_l']['std']:.3f} cm, "
           f"l = {s['l']['mean']:.1f}, covered {100 * s['covered_rate']:.0f} % ({run.n} trials)")
    record_property("paper_claim", msg)
    print(msg)
    assert s["gamma_per_l"]["mean"] < 1.0, msg
