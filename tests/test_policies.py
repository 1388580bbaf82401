"""Policies as plug-ins: a user's policy from a file through explore, sweeps, designs and studies,
replayed touch by touch against a NumPy version; what a policy reads decides what the kernel
computes (no flag to forget); bad policies refused with one line before anything is written.
"""

from __future__ import annotations

import csv
import dataclasses
import json
from pathlib import Path

import jax.numpy as jnp
import numpy as np
import pytest
import reference as R
from test_explore import assert_same_trials, ref_scenario, table_arrays

from hapjax.errors import HapjaxError
from hapjax.io.cli import main
from hapjax.model import policies as po
from hapjax.model.materials import default_table
from hapjax.model.scenarios import builtin_scenarios
from hapjax.studies.simulate import simulate

REPO = Path(__file__).resolve().parents[1]
MY = str(REPO / "examples" / "my_policy.py") + ":salient_neighbour"
MOST = str(REPO / "examples" / "my_policy.py") + ":most_salient"
H, B = 40, 4       # test_explore's and test_readings' (one compile for the same static settings)


@pytest.fixture(scope="module")
def table():
    return default_table()


@pytest.fixture(scope="module")
def scenarios(table):
    return {n: dataclasses.replace(sc, name="kt") for n, sc in builtin_scenarios(table).items()}


@pytest.fixture(scope="module")
def runs(table, scenarios):
    cache = {}

    def get(name, policy, kernel="fast", trials=B):
        k = (name, policy, kernel, trials)
        if k not in cache:
            cache[k] = simulate(scenarios[name], trials, table=table, policy=policy, max_touches=H, trace=True,
                                kernel=kernel, n_devices=1)
        return cache[k]
    return get


def ref_replay(table, sc, run, i, rule):
    """Every touch j ≥ 1 of trial i against `rule(maps, visited, last, shape)` of the NumPy
    reference's maps after touch j − 1 (`nearest`), which returns the voxels the policy may pick
    (its maxima within float32 rounding). Returns the number of touches checked and the failures."""
    m, task, _ = ref_scenario(sc)
    shape = m.shape
    t = table_arrays(table)
    V, N = m.size, len(t["mu_E"])
    loglik = np.zeros((V, N))
    visit = np.full(V, -1, np.int64)
    l = int(run.l[i])
    flat = [int(np.ravel_multi_index(tuple(p), shape)) for p in run.path[i, :l]]
    fails, n = [], 0
    for j in range(l):
        v = flat[j]
        if j >= 1:
            mp = R.maps(loglik, visit, flat[j - 1], shape, task, None, "nearest")
            allowed = rule(mp, visit >= 0, flat[j - 1], shape)
            n += 1
            if v not in allowed:
                fails.append((j, v, sorted(allowed)[:4]))
        loglik[v] += R.log_likelihood(t, run.e[i, j], run.c[i, j])
        if visit[v] < 0:
            visit[v] = j
    return n, fails


def _maxima(score, mask, tol):
    s = np.where(mask, score, -np.inf)
    return set(np.flatnonzero(s >= s.max() - tol).tolist())


def salient_neighbour_ref(mp, visited, last, shape):
    """NumPy version of examples/my_policy.py:salient_neighbour."""
    xyz = R.coords(shape)
    fresh = (np.max(np.abs(xyz - xyz[last]), axis=-1) == 1) & ~visited
    if fresh.any():
        return _maxima(mp["S"], fresh, 1e-6)
    return _maxima(mp["score"], np.ones_like(fresh), 1e-4)


def most_salient_ref(mp, visited, last, shape):
    return _maxima(mp["S"], np.ones_like(visited), 1e-6)


# ---------------------------------------------------------------- what a policy reads
def test_policy_reads_names_what_the_jaxpr_consumes():
    assert {"LI", "LU", "LS"} <= po.policy_reads("pi_tar")
    assert not po.policy_reads("greedy-uncertain") & {"S", "LS"}
    assert {"benchmark", "covered", "coords", "last"} <= po.policy_reads("edge-oracle")
    assert not po.reads_saliency("random-neighbour") and po.reads_saliency("pi_tar")
    assert po.reads_saliency(po.resolve_policy(MY))
    assert po.policy_reads(po.resolve_policy(MOST)) == {"S"}


def test_registry_lists_builtins_first_and_refuses_a_taken_name():
    assert po.policies()[:4] == ("pi_tar", "random-neighbour", "greedy-uncertain", "edge-oracle")
    with pytest.raises(HapjaxError, match="already registered"):
        po.register_policy("pi_tar", lambda x: jnp.int32(0))
    name = po.register_policy("test-first-voxel", lambda x: jnp.int32(0))
    assert name in po.policies()


# ---------------------------------------------------------------- a user's policy, replayed
@pytest.mark.parametrize("name", ["I", "III"])
def test_my_policy_replays_against_its_numpy_version(runs, table, scenarios, name):
    run = runs(name, MY)
    total = 0
    for i in range(run.n):
        n, fails = ref_replay(table, scenarios[name], run, i, salient_neighbour_ref)
        assert not fails, f"{name} trial {i}: (touch, voxel, reference's choices) {fails[:3]}"
        total += n
    assert total > 2 * B


def test_a_policy_that_reads_only_s_gets_the_sobel_without_a_flag(runs, table, scenarios):
    """S is computed because the policy's jaxpr reads it; with S left at zeros every touch after
    the first would go to voxel 0."""
    run = runs("I", MOST)
    assert len({tuple(p) for p in run.path[0, 1:int(run.l[0])]}) > 1
    for i in range(run.n):
        _, fails = ref_replay(table, scenarios["I"], run, i, most_salient_ref)
        assert not fails, fails[:3]


def test_replay_tells_the_policies_apart(runs, table, scenarios):
    """The replay is not vacuous: π_tar's trials fail under the user policy's rule."""
    run = runs("I", "pi_tar")
    assert any(ref_replay(table, scenarios["I"], run, i, salient_neighbour_ref)[1] for i in range(run.n))


@pytest.mark.slow   # the default run replays the policy against its NumPy version (above)
def test_my_policy_generic_equals_dense(runs):
    assert_same_trials(runs("III", MY, trials=2), runs("III", MY, kernel="dense", trials=2), 2, "III/my")


# ---------------------------------------------------------------- everywhere a policy is named
@pytest.mark.slow  # a tour of four commands; the default run keeps the policy in explore (test_readings)
def test_my_policy_through_explore_sweep_design_and_study(tmp_path, capsys):
    out = tmp_path / "e"
    assert main(["explore", "--scenario", "I", "--trials", "2", "--max-touches", "8", "--policy", MY,
                 "--quiet", "--out", str(out)]) == 0
    assert json.loads((out / "summary.json").read_text())["policy"] == MY
    rc = main(["sweep", "--study", "explore", "--scenario", "I", "--trials", "2", "--quiet",
               "--set", f"policy={MY},pi_tar", "--set", "max_touches=8", "--out", str(tmp_path / "s")])
    assert rc == 0, capsys.readouterr().err
    rows = list(csv.DictReader(open(tmp_path / "s" / "results.csv")))
    assert [r["policy"].rpartition(":")[2] for r in rows] == ["salient_neighbour", "pi_tar"]
    design = tmp_path / "d.csv"
    design.write_text(f"policy,beta\n{MY},9\npi_tar,4.5\n")
    rc = main(["sweep", "--study", "explore", "--scenario", "I", "--trials", "2", "--quiet",
               "--design", str(design), "--out", str(tmp_path / "d")])
    assert rc == 0, capsys.readouterr().err
    assert len(list(csv.DictReader(open(tmp_path / "d" / "results.csv")))) == 2
    study = tmp_path / "st.yaml"
    study.write_text(f"trials: 2\nstudies:\n  mine:\n    study: explore\n    scenarios: [I]\n"
                     f"    settings: {{policy: '{MY}', max_touches: 8}}\n")
    assert main(["study", str(study), "--quiet", "--out", str(tmp_path / "y")]) == 0, capsys.readouterr().err
    assert list((tmp_path / "y").rglob("results.csv"))


BAD = {
    "signature": ("def f(x, params):\n    return 0\n", "one argument"),
    "outside": ("import jax.numpy as jnp\ndef f(x):\n    return jnp.int32(10**6)\n", "outside the grid"),
    "nan": ("import jax.numpy as jnp\ndef f(x):\n    return jnp.nan\n", "not finite"),
    "float": ("import jax.numpy as jnp\ndef f(x):\n    return jnp.float32(3.0)\n", "integer"),
    "vector": ("import jax.numpy as jnp\ndef f(x):\n    return jnp.argsort(x.S)\n", "scalar"),
    "raises": ("def f(x):\n    return x.no_such_field\n", "fails on an example trial"),
    "import": ("import not_a_module_anywhere\ndef f(x):\n    return 0\n", "failed to import"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_a_bad_policy_is_one_line_exit_2_nothing_written(tmp_path, capsys, case):
    src, why = BAD[case]
    f = tmp_path / f"bad_{case}.py"
    f.write_text(src)
    out = tmp_path / "out"
    rc = main(["explore", "--scenario", "I", "--trials", "2", "--policy", f"{f}:f", "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1 and why in err, err
    assert not out.exists()


def test_missing_policy_file_or_name(tmp_path, capsys):
    for spec, why in ((f"{tmp_path}/nope.py:f", "no such file"), (f"{MY}x", "no function"),
                      ("no-such-policy", "not allowed")):
        rc = main(["sweep", "--study", "explore", "--trials", "2", "--set", f"policy={spec}",
                   "--out", str(tmp_path / "o")])
        err = capsys.readouterr().err.strip()
        assert rc == 2 and why in err and len(err.splitlines()) == 1, err
    assert not (tmp_path / "o").exists()


def test_a_policy_leaving_the_grid_mid_trial_is_reported(table, scenarios):
    """A policy inside the grid on the check's example, outside once 4 voxels are visited."""
    def late_out(x):
        return jnp.where(x.inputs.n_visited >= 4, x.visited.shape[0] + 7, jnp.argmax(x.LI + x.LU)).astype(jnp.int32)
    po.register_policy("test-late-out", late_out)
    with pytest.raises(HapjaxError, match="outside the grid"):
        simulate(scenarios["I"], 2, table=table, policy="test-late-out", max_touches=10, n_devices=1)
