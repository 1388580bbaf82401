"""Readings and policies as plug-ins: the generic kernel against the dense reference (kernels
agree), every built-in reading's trials replayed against its NumPy version in tests/reference.py,
the baseline policies' rules, the window kernel's readings on the generic kernel, and user
readings loaded from a file (and refused with one line when they are wrong).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import reference as R
from test_explore import assert_same_trials, ref_scenario, replay

import hapjax
from hapjax.errors import HapjaxError
from hapjax.io.cli import main
from hapjax.model import readings as rd
from hapjax.model.config import ExploreConfig
from hapjax.model.materials import default_table
from hapjax.model.params import ExploreParams
from hapjax.model.scenarios import builtin_scenarios
from hapjax.studies.simulate import simulate

REPO = Path(__file__).resolve().parents[1]
KNN3 = str(REPO / "examples" / "my_reading.py") + ":knn3"
NEW = ("nearest-face", "nearest-decay", "nearest-all", "decay-omega", KNN3)
REF_NAME = {KNN3: "knn3"}
#: Replay tolerance (log score), per reading where it is not 1e-4: none. (`nearest-all` spreads a
#: visited voxel's near-certain U ≈ 1e-6 over its Voronoi cell; it needed 0.05 until the
#: normalisation and the entropy kept 1 − P(M=k) to full relative precision, SPEC "Numerics".)
REPLAY_TOL: dict[str, float] = {}
POLICIES = ("random-neighbour", "greedy-uncertain", "edge-oracle")
#: test_explore's horizon, trial count and scenario name: the runs with the same static settings
#: (the window kernel's, the dense kernel's) are one compile for both files (the session's XLA cache)
H, B = 40, 4


@pytest.fixture(scope="module")
def table():
    return default_table()


@pytest.fixture(scope="module")
def scenarios(table):
    return {n: dataclasses.replace(sc, name="kt") for n, sc in builtin_scenarios(table).items()}


@pytest.fixture(scope="module")
def runs(table, scenarios):
    cache = {}

    def get(name, reading="nearest", policy="pi_tar", kernel="fast", trials=B, tie="first", params=None):
        k = (name, reading, policy, kernel, trials, tie, params)
        if k not in cache:
            cache[k] = simulate(scenarios[name], trials, table=table, reading=reading, policy=policy, tie=tie,
                                params=params, max_touches=H, trace=True, kernel=kernel, n_devices=1)
        return cache[k]
    return get


# ---------------------------------------------------------------- kernels agree
#: the kernels-agree check for every reading runs under -m slow; the default run keeps a reading
#: with the face rule (each reading's replay against its NumPy reference below runs by default,
#: the user reading of a file's included)
AGREE = [r if r == "nearest-face" else pytest.param(r, marks=pytest.mark.slow) for r in NEW]


@pytest.mark.parametrize("reading", AGREE)
def test_generic_equals_dense(runs, reading):
    """The kernel a reading runs on (the window kernel for the built-in cell-wise readings, the
    generic kernel for a user's) and its bookkeeping (nearest visited voxel, path, posteriors)
    give the dense kernel's trials, which recompute every input from the evidence."""
    # the run of B trials is the one the replay tests use (one compile per reading, not two); its
    # first two trials are checked against the dense kernel's
    fast, dense = runs("III", reading), runs("III", reading, kernel="dense", trials=2)
    assert_same_trials(fast, dense, 2, f"III/{reading}")


# the default run keeps the oracle's (each policy's rule is checked by default below)
@pytest.mark.parametrize("policy", [p if p == "edge-oracle" else pytest.param(p, marks=pytest.mark.slow)
                                    for p in POLICIES])
def test_policies_generic_equals_dense(runs, policy):
    fast, dense = runs("I", policy=policy), runs("I", policy=policy, kernel="dense", trials=2)
    assert_same_trials(fast, dense, 2, f"I/{policy}")


# under -m slow: by default the window kernel meets the dense kernel (test_explore) and the generic
# kernel meets the dense kernel (nearest-face above)
@pytest.mark.slow
@pytest.mark.parametrize("reading,tie", [("nearest", "first"), ("prior", "random"), ("nearest", "random"),
                                         ("prior", "first")])
def test_generic_kernel_gives_the_window_kernels_trials(runs, reading, tie):
    """The window kernel's two readings run on the generic kernel give its trials bit for bit."""
    for name in ("I", "II", "III"):
        assert_same_trials(runs(name, reading, tie=tie), runs(name, reading, kernel="generic", tie=tie), B,
                           f"{name}/{reading}/{tie}")


#: the cell-wise readings the window kernel runs (`readings.CELLS`); its trials against the
#: generic kernel's for each under -m slow (the default run replays the window kernel's trials
#: of both against the NumPy reference, and `nearest-face`'s against the dense kernel's)
CELLWISE = [pytest.param(r, marks=pytest.mark.slow) for r, c in rd.CELLS.items() if c.window]
#: far from the defaults: P(U|O) = B(3, 2), whose sup over a tile's U can lie inside it, b_S ≠ 1,
#: a wide σ; traced, so the same compiles as the defaults. (Not b_U < 1: the decay readings' U
#: then scores best within float32's last digits of 1, where kernels that round alike only up to
#: an ulp part at near-ties: SPEC "Numerics".)
OFF_DEFAULTS = ExploreParams(beta_U_a=3.0, beta_U_b=2.0, beta_S_b=1.5, u_sigma=3.0, alpha=1.02)


@pytest.mark.parametrize("reading", CELLWISE)
def test_window_kernel_gives_the_generic_kernels_trials(runs, reading):
    """A cell-wise reading on the window kernel (lazy U, hull bounds) gives the generic kernel's
    trials bit for bit, at the defaults and off them."""
    for params in (None, OFF_DEFAULTS):
        for name in ("I", "II", "III"):
            w = runs(name, reading, params=params)
            assert w.config.windowed
            assert_same_trials(w, runs(name, reading, kernel="generic", params=params), B, f"{name}/{reading}/{params}")


#: P(U|O) = B(3.71, 9.17) of a Table II fit's generation (nearest-face, generation 1, member 5):
#: a visited voxel's U soon falls below the clip of 1e-6, so the voxel and its face neighbours,
#: which take its U, tie exactly on log P(U|O), and often on the whole score
CLIPPED_U = ExploreParams(alpha=1.00858, beta=17.7998, beta_I_a=0.309277, beta_I_b=7.88605, beta_U_a=3.71157,
                          beta_U_b=9.16723, beta_S_a=25.1035, beta_S_b=1.65484, stop_coverage=0.997537)


@pytest.mark.slow   # a regression of one tie (the default run replays nearest-face's trials)
def test_face_reading_keeps_exact_ties_of_the_generic_kernel(runs, scenarios, table):
    """Under `nearest-face` the window kernel writes log P(U|O) of the touched voxel and of its
    face neighbours as one value, so their exact ties break by index as the generic kernel's do
    (written by two ops, the copies differed in the last bit: 21 of 64 trials of Scenario I
    parted). Trials 4–7 of Scenario I, where trial 4 meets such a tie at touch 15, on the window
    and generic kernels' shapes of the other tests (first_trial moves only the keys)."""
    kw = dict(table=table, reading="nearest-face", params=CLIPPED_U, max_touches=H, trace=True, n_devices=1,
              first_trial=4)
    w = simulate(scenarios["I"], B, **kw)
    assert w.config.windowed
    assert_same_trials(w, simulate(scenarios["I"], B, kernel="generic", **kw), B, "I/nearest-face/clipped U")


# ---------------------------------------------------------------- replay against the reference
@pytest.mark.parametrize("reading", NEW)
def test_replay_against_reference(runs, table, scenarios, reading, record_property):
    """Every touch of every trial is the argmax of the NumPy reference's score under the same
    reading (within float32 rounding), on all three scenarios."""
    ref = REF_NAME.get(reading, reading)
    tot = dif = 0
    for name in ("I", "II", "III"):
        run = runs(name, reading)
        for i in range(run.n):
            l = int(run.l[i])
            n, differs, _, failures = replay(table, scenarios[name], run.path[i], run.e[i], run.c[i], l, ref,
                                             tol=REPLAY_TOL.get(ref, 1e-4))
            assert not failures, f"{name}/{reading} trial {i}: off the reference argmax: {failures[:3]}"
            tot, dif = tot + n, dif + differs
    record_property("replay", f"{ref}: reference argmax differs at {dif}/{tot} touches (near ties)")


def test_replay_tells_the_readings_apart(runs, table, scenarios):
    """The replay is not vacuous: each new reading's trials fail under `nearest` somewhere."""
    for reading in NEW:
        caught = False
        for name in ("I", "III"):
            run = runs(name, reading)
            for i in range(run.n):
                if replay(table, scenarios[name], run.path[i], run.e[i], run.c[i], int(run.l[i]), "nearest")[3]:
                    caught = True
                    break               # one trial off `nearest` is the point: the rest adds nothing
            if caught:
                break
        assert caught, reading


def test_u_sigma_is_traced_and_matters(runs, table, scenarios):
    narrow = ExploreParams(u_sigma=0.5)
    run = runs("I", "nearest-decay", params=narrow)
    for i in range(run.n):   # replayed with the same σ
        out = replay(table, scenarios["I"], run.path[i], run.e[i], run.c[i], int(run.l[i]), "nearest-decay",
                     params={"u_sigma": 0.5})
        assert not out[3]
    assert not np.array_equal(run.path, runs("I", "nearest-decay").path)


# ---------------------------------------------------------------- the baseline policies
def test_edge_oracle_goes_to_the_nearest_uncovered_benchmark_voxel(runs, scenarios):
    for name in ("I", "III"):
        run = runs(name, policy="edge-oracle")
        m, _, bench = ref_scenario(scenarios[name])
        bflat = np.flatnonzero(bench.reshape(-1))
        xyz = R.coords(m.shape)
        for i in range(run.n):
            l = int(run.l[i])
            for j in range(1, l):
                cov = np.zeros(m.size, bool)
                for p in run.path[i, :j]:
                    lo, hi = np.maximum(p - 1, 0), np.minimum(p + 1, np.array(m.shape) - 1)
                    box = np.all((xyz >= lo) & (xyz <= hi), axis=1)
                    cov |= box
                todo = bflat[~cov[bflat]]
                d2 = np.sum((xyz[todo] - run.path[i, j - 1]) ** 2, axis=1)
                want = todo[np.flatnonzero(d2 == d2.min())[0]]
                assert np.array_equal(run.path[i, j], xyz[want]), (name, i, j)
        assert run.covered.all() and run.gamma_per_l.max() == 0.0


def test_random_neighbour_steps_to_a_face_neighbour(runs):
    run = runs("II", policy="random-neighbour", trials=B)
    for i in range(run.n):
        seen = {tuple(run.path[i, 0])}
        for j in range(1, int(run.l[i])):
            step = run.path[i, j] - run.path[i, j - 1]
            assert np.sum(np.abs(step)) == 1, (i, j, step)
            prev = run.path[i, j - 1]
            fresh = [tuple(prev + d) for d in ((1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0))
                     if 0 <= prev[0] + d[0] < 30 and 0 <= prev[1] + d[1] < 60 and tuple(prev + d) not in seen]
            if fresh:
                assert tuple(run.path[i, j]) in fresh, (i, j)
            seen.add(tuple(run.path[i, j]))
    assert len({tuple(map(tuple, run.path[i, :5])) for i in range(run.n)}) > 1   # trials differ


def test_greedy_uncertain_is_pi_tar_without_saliency(runs, table, scenarios):
    """Replayed with P(S|O,T) made flat (Beta(1, 1): log density 0), π_tar's reference argmax is
    greedy-uncertain's choice; with the paper's P(S|O,T) it is not."""
    run = runs("III", policy="greedy-uncertain")
    flat_S = {"beta_S_a": 1.0, "beta_S_b": 1.0}
    for i in range(run.n):
        l = int(run.l[i])
        assert not replay(table, scenarios["III"], run.path[i], run.e[i], run.c[i], l, "nearest", flat_S)[3]
    assert any(replay(table, scenarios["III"], run.path[i], run.e[i], run.c[i], int(run.l[i]), "nearest")[3]
               for i in range(run.n))


# ---------------------------------------------------------------- the registry and user readings
def test_registry_lists_builtins_first_and_refuses_a_taken_name():
    assert rd.readings()[:6] == ("prior", "nearest", "nearest-face", "nearest-decay", "nearest-all", "decay-omega")
    with pytest.raises(HapjaxError, match="already registered"):
        rd.register_reading("nearest", lambda x, p: (x.omega, x.U))
    name = rd.register_reading("test-flat", lambda x, p: (x.omega * 0 + 0.5, x.U))
    assert name in rd.readings() and ExploreConfig(name).reading == name


def test_knn3_matches_its_reference_on_the_example_inputs():
    x = rd.example_inputs((5, 4, 2), 10, seed=3)
    fn = rd.get_reading(rd.resolve_reading(KNN3))
    om, U = fn(x, ExploreParams().as_arrays())
    p = np.exp(np.asarray(x.log_post, np.float64))
    visit = np.where(np.asarray(x.visited), np.asarray(x.first_visit), -1)
    U_ref, om_ref = R.filled_maps(p, visit, (5, 4, 2), np.asarray(x.task), "knn3")
    np.testing.assert_allclose(np.asarray(om), om_ref, atol=1e-5)
    np.testing.assert_array_equal(np.asarray(U), np.where(np.asarray(x.visited), np.asarray(x.U), 1.0))


BAD = {
    "signature": "def f(x):\n    return x.omega, x.U\n",
    "shapes": "def f(x, params):\n    return x.omega[:3], x.U\n",
    "nan": "import jax.numpy as jnp\ndef f(x, params):\n    return x.omega * jnp.nan, x.U\n",
    "returns": "def f(x, params):\n    return x.omega\n",
    "import": "import not_a_module_anywhere\ndef f(x, params):\n    return x.omega, x.U\n",
}
WHY = {"signature": "two arguments", "shapes": "shape", "nan": "not finite", "returns": "returns",
       "import": "failed to import"}


@pytest.mark.parametrize("case", sorted(BAD))
def test_a_bad_user_reading_is_one_line_and_exit_2(tmp_path, capsys, case):
    f = tmp_path / f"bad_{case}.py"
    f.write_text(BAD[case])
    out = tmp_path / "out"
    rc = main(["explore", "--scenario", "I", "--trials", "2", "--max-touches", "5", "--reading", f"{f}:f",
               "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1 and WHY[case] in err, err
    assert not out.exists()


def test_missing_file_and_missing_name(tmp_path, capsys):
    for spec, why in ((f"{tmp_path}/nope.py:knn3", "no such file"), (f"{REPO}/examples/my_reading.py:knn4", "no function")):
        rc = main(["explore", "--scenario", "I", "--trials", "2", "--reading", spec, "--out", str(tmp_path / "o")])
        err = capsys.readouterr().err.strip()
        assert rc == 2 and why in err and len(err.splitlines()) == 1, err
    assert not (tmp_path / "o").exists()


def test_a_reading_that_turns_nan_mid_trial_is_reported(table, scenarios):
    """A reading finite on the check's example but NaN once the trial has 5 visited voxels."""
    import jax.numpy as jnp

    def late_nan(x, params):
        return jnp.where(x.n_visited >= 5, jnp.nan, x.omega[x.nearest]), x.U
    rd.register_reading("test-late-nan", late_nan)
    with pytest.raises(HapjaxError, match="non-finite"):
        simulate(scenarios["I"], 2, table=table, reading="test-late-nan", max_touches=12, n_devices=1)


def test_cli_reading_and_policy_and_fill_alias(tmp_path, capsys):
    rc = main(["explore", "--scenario", "I", "--trials", "2", "--max-touches", "8", "--reading", KNN3,
               "--policy", "greedy-uncertain", "--out", str(tmp_path / "k")])
    assert rc == 0 and (tmp_path / "k" / "summary.json").exists()
    assert main(["explore", "--scenario", "I", "--trials", "2", "--fill", "prior", "--reading", "nearest",
                 "--out", str(tmp_path / "x")]) == 2
    assert "disagree" in capsys.readouterr().err
    # 4 trials, 12 touches, two devices: test_study's compiled 'prior' kernel
    assert hapjax.simulate("I", 4, fill="prior", max_touches=12).config.reading == "prior"


@pytest.mark.slow  # a sweep that compiles per reading and policy (test_streams sweeps a reading's σ by default)
def test_sweep_over_readings_and_policies(tmp_path, capsys):
    """`reading`, `policy` and `u_sigma` sweep like any parameter: one results row per setting with
    their columns; `fill` and `reading` together are refused."""
    import csv

    out = tmp_path / "s"
    rc = main(["sweep", "--study", "explore", "--scenario", "I", "--trials", "2", "--quiet",
               "--set", f"reading=nearest,{KNN3}", "--set", "policy=pi_tar,edge-oracle",
               "--set", "max_touches=6", "--out", str(out)])
    assert rc == 0, capsys.readouterr().err
    rows = list(csv.DictReader(open(out / "results.csv")))
    assert [(r["reading"].rpartition(":")[2], r["policy"]) for r in rows] == [
        ("nearest", "pi_tar"), ("nearest", "edge-oracle"), ("knn3", "pi_tar"), ("knn3", "edge-oracle")]
    assert float(rows[1]["gamma_per_l_mean"]) == 0.0          # the oracle stays on the benchmark
    rc = main(["sweep", "--study", "explore", "--trials", "2", "--set", "fill=prior", "--set", "reading=nearest",
               "--out", str(tmp_path / "both")])
    assert rc == 2 and "not both" in capsys.readouterr().err and not (tmp_path / "both").exists()
    rc = main(["sweep", "--study", "explore", "--trials", "2", "--set", "reading=nope.py:f",
               "--out", str(tmp_path / "bad")])
    assert rc == 2 and "no such file" in capsys.readouterr().err and not (tmp_path / "bad").exists()
