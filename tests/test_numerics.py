"""Numerics at the edges of the parameter box (issue 24, SPEC "Numerics"): with π_tar's eight
parameters anywhere over 0.1×–10× their defaults, every touch the engine (the window kernel)
chooses is the float64 reference's argmax within TOL, and the Beta log-densities hapjax forms in
log space agree with float64 where a float32 map would have lost its digits.

The box is log-scaled: each parameter is its default times 10^u, u uniform on [−1, 1]; for the
inhibition exponents it is α − 1 and β − 1 that are scaled (α = 1 + 0.01·f as in the studies; β
must stay above 1, so β = 1 + 8·f). One compile per reading serves every example (parameters and
scenarios are traced), so the examples cost their trials and the float64 replay only.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import reference as R
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from hapjax.engine.kernels import log_inhibition, max_sq_distance
from hapjax.model import target as tar
from hapjax.model.materials import default_table
from hapjax.model.params import ExploreParams
from hapjax.studies.simulate import simulate

TOL = 1e-4          # log units: the chosen voxel's float64 score is within TOL of the float64 max
H = 40              # touch limit and
TRIALS = 4          # trials per scenario and reading of the property test: test_explore's (H, B),
                    # one device, so that both load one compiled kernel per reading (and the
                    # issue-24 replay's chunks of 4 to 100 touches are test_explore's chunk test's)
FILLS = ("nearest", "prior")
NAMES = ("I", "II", "III")
DEFAULTS = ExploreParams()
BETA_NAMES = ("beta_I_a", "beta_I_b", "beta_U_a", "beta_U_b", "beta_S_a", "beta_S_b")

#: the vector of issue 24: Scenario I, `nearest`, seed 5, trial 2 left the float64 argmax at two
#: touches (score gaps 0.0021 and 0.0046) when I was formed in float32 next to 1 − 1e-6
ISSUE_24 = ExploreParams(alpha=1.0192, beta=45.657, beta_I_a=1.5342, beta_I_b=0.8282, beta_U_a=19.135,
                         beta_U_b=1.0447, beta_S_a=3.1543, beta_S_b=3.2067)


def box_params(u) -> ExploreParams:
    """The parameter vector at log-factors u (8,), each in [−1, 1] (factor 10^u)."""
    f = [10.0 ** float(x) for x in u]
    kw = dict(alpha=1.0 + (DEFAULTS.alpha - 1.0) * f[0], beta=1.0 + (DEFAULTS.beta - 1.0) * f[1])
    kw.update({n: getattr(DEFAULTS, n) * fk for n, fk in zip(BETA_NAMES, f[2:])})
    return ExploreParams(**kw)


@pytest.fixture(scope="module")
def table():
    return default_table()


#: float32's absolute error of S near 1 (a Sobel sum of 16 units of weight, a square root and a
#: division by 16): a few ulps of 1 (SPEC "Numerics", S near 1)
S_ULPS = 4 * 2.0**-24


def s_near_one(s_pair, params) -> float:
    """What float32 may cost log P(S|O) at the two voxels' S near 1: |b_S − 1|·δ/(1 − S) each
    (1 − S no smaller than the clip's 10⁻⁶), negligible unless S is within some 10⁻⁵ of 1 and
    b_S is far from 1."""
    room = np.maximum(1.0 - np.asarray(s_pair, np.float64), 1e-6)
    return float(abs(float(params.beta_S_b) - 1.0) * np.sum(S_ULPS / room))


def off_argmax(table, run, params, fill):
    """(touches checked, [(trial, touch, gap, voxel, float64 argmax)] beyond TOL) of a traced run."""
    sc = run.scenario
    m = np.asarray(sc.materials)
    task = tuple(int(t) for t in sc.task)
    n, bad = 0, []
    for i in range(len(run.l)):
        l = int(run.l[i])
        samples = np.stack([run.e[i, :l], run.c[i, :l]], axis=-1).astype(np.float64)
        gaps, best, s_pair = R.replay_gaps(table.as_numpy(), m, task, run.path[i, :l], samples, params, fill,
                                             omega_grid=True)
        n += len(gaps)
        allow = np.array([s_near_one(sp, params) for sp in s_pair])
        for j in np.flatnonzero(gaps > TOL + allow):
            bad.append((i, int(j) + 1, float(gaps[j]), tuple(run.path[i, j + 1].tolist()),
                        tuple(int(q) for q in np.unravel_index(best[j], m.shape))))
    return n, bad


def test_issue_24_vector_replays_against_float64(table):
    """The issue's vector, its three trials (and a fourth: one chunk of 4) to the paper's 100
    touches: every touch is the float64 argmax within TOL (in fact within 1e-6 since log P(I|O) is
    formed in log space)."""
    run = simulate("I", trials=TRIALS, seed=5, table=table, params=ISSUE_24, fill="nearest", max_touches=100,
                   trace=True, chunk=TRIALS, n_devices=1)
    n, bad = off_argmax(table, run, ISSUE_24, "nearest")
    assert n == int(np.sum(run.l)) - TRIALS and not bad, bad


def check_box(table, u, seed, trials, horizon):
    """`trials` trials of each scenario under both readings at the box's point u, every touch
    within TOL of the float64 argmax (ties aside: a touch within TOL of the maximum passes)."""
    p = box_params(u)
    for fill in FILLS:
        for name in NAMES:
            run = simulate(name, trials=trials, seed=seed, table=table, params=p, fill=fill,
                           max_touches=horizon, trace=True, chunk=TRIALS, n_devices=1)
            n, bad = off_argmax(table, run, p, fill)
            assert n > 0 and not bad, (p, seed, name, fill, bad[:5])


BOX = st.lists(st.floats(-1.0, 1.0), min_size=8, max_size=8)


@settings(max_examples=5, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(u=BOX, seed=st.integers(0, 2**20))
def test_box_touches_are_float64_argmax(table, u, seed):
    """Over the 0.1×–10× box: 5 vectors × 3 scenarios × 2 readings × 4 trials of ≤ 40 touches."""
    check_box(table, u, seed, TRIALS, H)


@pytest.mark.slow
@settings(max_examples=60, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(u=BOX, seed=st.integers(0, 2**20))
def test_box_touches_are_float64_argmax_long(table, u, seed):
    """The same to the paper's 100 touches, 60 vectors × 3 scenarios × 2 readings × 2 trials (-m slow)."""
    check_box(table, u, seed, 2, 100)


# ---------------------------------------------------------------- the log-space terms themselves
SHAPES = [(30, 60, 1), (7, 8, 5)]


@settings(max_examples=40, deadline=None, derandomize=True)
@given(u=st.lists(st.floats(-1.0, 1.0), min_size=4, max_size=4))
@example(u=[1.0, -1.0, 1.0, 0.0])     # α 1.1, β 1.8, a 10: I down to the clip at f's peak
def test_log_inhibition_matches_float64(u):
    """log P(I|O) at every squared distance of the grid, against float64 I (whose 1 − I keeps ten
    digits at 1e-6): within 1e-5·(1 + |value|) over the box, where the float32 map I was off by up
    to 0.05·|b − 1| next to the clip — plus, near I = 0 (the distance where f peaks), float32's
    own conditioning there: log(1 − I) carries an absolute rounding of some 1e-7 (a sum of terms of
    order 0.1–1), so log I carries 1e-7 / I, times |a − 1| in the density. No float32 formula of
    f avoids that short of expanding f around its peak; the bound is that conditioning, not
    slack (docs/SPEC.md, Numerics)."""
    f = [10.0 ** x for x in u]
    alpha, beta = 1.0 + 0.01 * f[0], 1.0 + 8.0 * f[1]
    a, b = 1.0 * f[2], 2.5 * f[3]
    p = ExploreParams(alpha=alpha, beta=beta, beta_I_a=a, beta_I_b=b).as_arrays()
    for shape in SHAPES:
        d2 = np.arange(max_sq_distance(shape) + 1)
        got = np.asarray(jax.jit(log_inhibition, static_argnums=1)(p, shape, jnp.asarray(d2, jnp.float32)))
        I = R.inhibition(np.sqrt(d2) / R.d_max(shape), float(p.alpha), float(p.beta))
        want = R.log_beta(I, float(p.beta_I_a), float(p.beta_I_b))
        err = np.abs(got - want)
        cond = abs(float(p.beta_I_a) - 1.0) * 4e-7 / np.maximum(I, 1e-6)
        assert np.all(err <= 1e-5 * (1.0 + np.abs(want)) + cond), (shape, p, int(np.argmax(err)), float(err.max()))


def test_log_beta_of_logs_is_the_clip_in_log_space():
    """Below EPS and above 1 − EPS the density is that at the clip; inside, (a−1) log x +
    (b−1) log(1−x) − log B(a, b) from the logs given, whatever float32 x would round to."""
    a, b = jnp.float32(0.4), jnp.float32(0.3)
    lx = jnp.asarray([-np.inf, -30.0, math.log(1e-6), -1e-7, -1e-7, 0.0], jnp.float32)
    l1 = jnp.asarray([0.0, -1e-13, math.log1p(-1e-6), math.log(1.2e-6), -40.0, -np.inf], jnp.float32)
    got = np.asarray(tar.log_beta_of_logs(lx, l1, a, b))
    x = np.array([1e-6, 1e-6, 1e-6, 1.0 - 1.2e-6, 1.0 - 1e-6, 1.0 - 1e-6])
    np.testing.assert_allclose(got, R.log_beta(x, 0.4, 0.3), rtol=2e-6, atol=2e-6)
    # log_beta of a float32 x is the same clip: at the ends and past them
    xs = jnp.asarray([0.0, -0.5, 1e-7, 1.0, 2.0], jnp.float32)
    np.testing.assert_allclose(np.asarray(tar.log_beta(xs, a, b)),
                               R.log_beta([1e-6, 1e-6, 1e-6, 1 - 1e-6, 1 - 1e-6], 0.4, 0.3), rtol=2e-6, atol=2e-6)


def test_log1mexp():
    x = np.array([0.0, -1e-30, -1e-7, -1e-3, -0.5, -math.log(2.0), -0.7, -5.0, -50.0, -np.inf])
    got = np.asarray(tar.log1mexp(jnp.asarray(x, jnp.float32)), np.float64)
    x64 = np.asarray(x, np.float32).astype(np.float64)
    with np.errstate(divide="ignore"):
        want = np.where(x64 > -0.5, np.log(-np.expm1(x64)), np.log1p(-np.exp(x64)))
    fin = np.isfinite(want)
    np.testing.assert_allclose(got[fin], want[fin], rtol=2e-6, atol=1e-30)
    assert got[0] == -np.inf and got[-1] == 0.0


@settings(max_examples=50, deadline=None, derandomize=True)
@given(gaps=st.lists(st.floats(8.0, 30.0), min_size=9, max_size=9), shift=st.floats(-300.0, 0.0))
def test_near_certain_posterior_keeps_its_entropy(gaps, shift):
    """One material ahead of the other nine by 8–30 nats: 1 − P(M=k) is 1e-4 … 1e-13, far below
    float32's ulp of 1. The normalised log posterior (`perception.normalize`), U from it
    (`target.uncertainty`) and U from the probabilities (`readings.entropy_u`, the decay readings)
    each keep U to 1e-5 relative against float64, where logsumexp's log(1 + s) and −p log p of a
    p rounded to 1 lost up to all of it (U 1.94e-6 against 1.95e-6 moved a touch 0.15 log units)."""
    from hapjax.model import perception as per
    from hapjax.model import readings as rd
    ll = np.concatenate([[0.0], -np.asarray(gaps)]) + shift
    ll32 = np.asarray(ll, np.float32)
    x = ll32.astype(np.float64)
    p = np.exp(x - x.max())
    p /= p.sum()
    want = -np.sum(p * np.log(p)) / math.log(10)
    lp = np.asarray(per.normalize(jnp.asarray(ll32)))
    np.testing.assert_allclose(np.exp(lp.astype(np.float64)).sum(), 1.0, rtol=1e-6)
    got = float(tar.uncertainty(jnp.asarray(lp)))
    assert abs(got - want) <= 1e-5 * want, (got, want)
    got_p = float(rd.entropy_u(jnp.exp(jnp.asarray(lp))[:, None])[0])
    assert abs(got_p - want) <= 1e-5 * want, (got_p, want)
