"""The generic kernel's slot pool and the inputs it keeps for readings.

- Trials do not depend on how many slots run them, on the chunk or on the device count (the
  pool refills a slot as its trial stops; each trial is stepped with its own touch index).
- `knearest` (the K nearest visited voxels, kept touch by touch) against a brute-force NumPy
  ranking, ties in visit order; the dense kernel's `knearest` against the same.
- `inputs_read` finds the inputs a reading reads, so the kernel keeps `knearest` only for those.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import reference as R

from hapjax.engine.kernels import broadcast_params, run_batch, trial_keys
from hapjax.engine.kernels.dense import dense_inputs
from hapjax.engine.kernels.generic import insert_nearest
from hapjax.model import readings as rd
from hapjax.model.config import ExploreConfig
from hapjax.model.materials import default_table
from hapjax.model.params import ExploreParams
from hapjax.model.scenarios import builtin_scenarios
from hapjax.studies.simulate import default_chunk, simulate

REPO = Path(__file__).resolve().parents[1]
KNN3 = str(REPO / "examples" / "my_reading.py") + ":knn3"
FIELDS = ("l", "gamma", "gamma_per_l", "covered", "path", "e", "c", "active", "bad")


@pytest.fixture(scope="module")
def table():
    return default_table()


@pytest.fixture(scope="module")
def scenario(table):
    return dataclasses.replace(builtin_scenarios(table)["I"], name="")


def _batch(table, scenario, reading, n, slots, horizon=37, policy="pi_tar", kernel="generic"):
    cfg = ExploreConfig(rd.resolve_reading(reading), horizon=horizon, policy=policy)
    p = broadcast_params(ExploreParams(max_touches=horizon), n)
    return run_batch(table, scenario, p, trial_keys(0, np.arange(n)), cfg, True, kernel, None, slots)


@pytest.mark.parametrize("reading", [pytest.param(r, marks=pytest.mark.slow) for r in ("nearest-decay", KNN3)])
def test_trials_do_not_depend_on_the_slots(table, scenario, reading):
    """6 trials through 2, 3 and 6 slots (a horizon of 37, not a multiple of the pool's block
    of touches): every result and every touch of the trace identical."""
    runs = {s: _batch(table, scenario, reading, 6, s) for s in (2, 3, 6)}
    if reading == "nearest-decay":   # trials stop at different touches: slots refill out of step
        assert len(set(np.asarray(runs[6].l).tolist())) > 1 and int(np.min(runs[6].l)) < 37
        # and each trial is the one its key makes: the dense kernel runs every trial on its own
        dense = _batch(table, scenario, reading, 6, None, kernel="dense")
        for f in ("l", "gamma", "path", "e", "c", "active"):
            np.testing.assert_array_equal(np.asarray(getattr(runs[2], f)), np.asarray(getattr(dense, f)), err_msg=f)
    for s in (2, 3):
        for f in FIELDS:
            np.testing.assert_array_equal(np.asarray(getattr(runs[s], f)), np.asarray(getattr(runs[6], f)),
                                          err_msg=f"{reading} slots={s} field {f}")


def test_one_trial_per_slot_matches_many_per_slot_on_a_policy(table, scenario):
    a, b = _batch(table, scenario, "nearest", 5, 2, policy="random-neighbour"), \
        _batch(table, scenario, "nearest", 5, 5, policy="random-neighbour")
    for f in FIELDS:
        np.testing.assert_array_equal(np.asarray(getattr(a, f)), np.asarray(getattr(b, f)), err_msg=f)


# a compile per chunk and device count; the default run keeps the fast kernel's chunk and device
# tests (test_explore) and the pool's one-trial-per-slot test
@pytest.mark.slow
def test_trials_do_not_depend_on_chunk_or_devices(table, scenario):
    """`simulate` on the generic kernel: chunks of 3 on two devices (slots refilled within each
    device's share) give the trials of one chunk of 9 on one device."""
    kw = dict(table=table, reading="nearest-decay", max_touches=20, trace=True, kernel="generic")
    a = simulate(scenario, 9, chunk=3, n_devices=2, **kw)
    b = simulate(scenario, 9, chunk=9, n_devices=1, **kw)
    for f in ("l", "gamma", "path", "e", "c", "active"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)


def test_default_chunk_follows_the_kernel():
    assert default_chunk(ExploreConfig("nearest")) == 2048
    assert default_chunk(ExploreConfig("nearest-decay")) == 2048     # the window kernel's (cell-wise)
    assert default_chunk(ExploreConfig("nearest-all")) == 2048        # ... without windows (Cell.proof)
    assert default_chunk(ExploreConfig("examples/my_reading.py:knn3")) == 4096   # the generic kernel's
    assert default_chunk(ExploreConfig("nearest", policy="edge-oracle")) == 4096
    assert default_chunk(ExploreConfig("nearest"), kernel="generic") == 4096


# ---------------------------------------------------------------- the K nearest visited voxels
def _brute_knearest(shape, visits, K):
    """(K, V) the K nearest of `visits` (in visit order) for every voxel, ties in visit order."""
    order, d2 = R.k_nearest(shape, visits, K)
    V = int(np.prod(shape))
    kn = np.full((V, K), -1)
    kd = np.full((V, K), np.inf)
    kn[:, :order.shape[1]] = np.asarray(visits)[order]
    kd[:, :order.shape[1]] = d2
    return kn.T, kd.T


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_insert_nearest_matches_a_brute_force_ranking(seed):
    """Random visit sequences on a 5×4×3 grid, revisits included (they change nothing): after
    every touch the kept ranking is the brute-force one, equidistant voxels in visit order."""
    shape, K = (5, 4, 3), rd.K_NEAREST
    V = int(np.prod(shape))
    rng = np.random.default_rng(seed)
    xyz = R.coords(shape)
    kn = jnp.full((K, V), -1, jnp.int32)
    kd = jnp.full((K, V), jnp.inf, jnp.float32)
    step = jax.jit(insert_nearest)
    visits = []
    for _ in range(12):
        v = int(rng.choice(visits)) if visits and rng.random() < 0.25 else int(rng.integers(V))
        new = v not in visits
        if new:
            visits.append(v)
        d2 = jnp.asarray(np.sum((xyz - xyz[v]) ** 2, axis=1), jnp.float32)
        kn, kd = step(kn, kd, jnp.int32(v), d2, jnp.bool_(new))
        want_n, want_d = _brute_knearest(shape, visits, K)
        np.testing.assert_array_equal(np.asarray(kn), want_n)
        np.testing.assert_array_equal(np.asarray(kd), want_d)


def test_dense_knearest_matches_the_brute_force_ranking(table):
    sc = builtin_scenarios(table)["I"]
    shape, V = sc.shape, sc.materials.size
    rng = np.random.default_rng(4)
    visits = list(rng.choice(V, size=9, replace=False))
    t = np.full(V, np.iinfo(np.int32).max, np.int32)
    t[visits] = np.arange(len(visits))
    x = dense_inputs(sc, jnp.zeros((V, table.n), jnp.float32), jnp.asarray(t), jnp.int32(visits[-1]), 16)
    want_n, want_d = _brute_knearest(shape, visits, rd.K_NEAREST)
    np.testing.assert_array_equal(np.asarray(x.knearest), want_n)
    np.testing.assert_array_equal(np.asarray(x.d2_knearest), want_d)


def test_knn3_matches_its_reference_with_more_visits_than_three():
    x = rd.example_inputs((5, 4, 2), 10, seed=5, n_visits=8)
    om, U = rd.get_reading(rd.resolve_reading(KNN3))(x, ExploreParams().as_arrays())
    p = np.exp(np.asarray(x.log_post, np.float64))
    visit = np.where(np.asarray(x.visited), np.asarray(x.first_visit), -1)
    _, om_ref = R.filled_maps(p, visit, (5, 4, 2), np.asarray(x.task), "knn3")
    np.testing.assert_allclose(np.asarray(om), om_ref, atol=1e-5)


def test_inputs_read_names_what_a_reading_reads():
    assert rd.inputs_read("prior") == {"omega", "U"}
    assert rd.inputs_read("nearest") == {"omega", "U", "nearest"}
    assert "post_nearest" in rd.inputs_read("nearest-decay") and "knearest" not in rd.inputs_read("nearest-decay")
    assert "knearest" in rd.inputs_read(rd.resolve_reading(KNN3))
    name = rd.register_reading("test-k-distance", lambda x, p: (x.omega, jnp.minimum(x.d2_knearest[1], 1.0)))
    assert rd.inputs_read(name) == {"omega", "d2_knearest"}
