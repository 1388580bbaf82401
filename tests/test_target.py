"""π_tar functions (hapjax.model.target) in lockstep with the NumPy/SciPy reference and golden.json."""

from __future__ import annotations

import json
import math
from functools import partial
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import reference as R

from hapjax.model import target as tar
from hapjax.model.params import ExploreParams

GOLDEN = json.loads(Path("/work/shared/golden.json").read_text()) if Path("/work/shared/golden.json").exists() else None
needs_golden = pytest.mark.skipif(GOLDEN is None, reason="/work/shared/golden.json not available")

SHAPES = [(30, 60, 1), (7, 8, 5), (1, 1, 1), (1, 6, 1), (4, 1, 3), (2, 2, 2)]
AB = [(1.01, 9.0), (1.0, 9.0), (2.0, 3.0), (1.3, 5.0), (3.0, 1.5)]
BETAS = [(1.0, 2.5), (4.0, 1.0), (3.0, 1.0), (2.0, 2.0), (0.5, 0.7)]
N = 10

# The lockstep tests call the functions jitted (as the kernels do: one compile per shape instead
# of one per primitive); test_jit_and_vmap_invariance checks eager == jit separately.
inhibition = jax.jit(tar.inhibition)
uncertainty = jax.jit(tar.uncertainty)
omega = jax.jit(tar.omega, static_argnums=(1, 2))
saliency = jax.jit(tar.saliency)
log_beta = jax.jit(tar.log_beta)
log_target_posterior = jax.jit(tar.log_target_posterior)
select_target = jax.jit(tar.select_target)


def close(x, ref, rtol=1e-5, atol=1e-6):
    x = np.asarray(x, np.float64)
    ref = np.asarray(ref, np.float64)
    assert x.shape == ref.shape, (x.shape, ref.shape)
    err = np.abs(x - ref)
    bad = err > rtol * np.abs(ref) + atol
    assert not bad.any(), (f"{bad.sum()} of {bad.size} entries off; worst at {np.unravel_index(np.argmax(err - rtol * np.abs(ref)), err.shape)}: "
                           f"got {x.reshape(-1)[np.argmax((err - rtol * np.abs(ref)).reshape(-1))]}, "
                           f"ref {ref.reshape(-1)[np.argmax((err - rtol * np.abs(ref)).reshape(-1))]}")


def random_log_post(rng, shape, peaked=False):
    """float32 normalised log posteriors (shape + (N,)): smooth, or sharply peaked like after touches."""
    logits = rng.normal(size=shape + (N,)) * (30.0 if peaked else 2.0)
    lp = logits - np.log(np.sum(np.exp(logits - logits.max(-1, keepdims=True)), -1, keepdims=True)) - logits.max(-1, keepdims=True)
    return lp.astype(np.float32)


def random_omega(rng, shape):
    """Ω maps mixing smooth values, exact 0 / 0.5 / 1 plateaus and a step, in float32."""
    u = rng.uniform(size=shape)
    plateau = rng.choice([0.0, 0.5, 1.0], size=shape)
    m = np.where(rng.uniform(size=shape) < 0.5, plateau, u)
    return m.astype(np.float32)


# ---------------------------------------------------------------- d_max, Θ, I
@pytest.mark.parametrize("shape", SHAPES)
def test_d_max(shape):
    assert tar.d_max(shape) == pytest.approx(R.d_max(shape), rel=1e-12, abs=1e-12)


@needs_golden
def test_d_max_theta_golden():
    assert tar.d_max((30, 60, 1)) == pytest.approx(GOLDEN["d_max"], rel=1e-12)
    assert math.exp(float(tar.log_theta(1.01, 9.0))) == pytest.approx(GOLDEN["Theta"], rel=1e-5)
    assert R.theta(1.01, 9.0) == pytest.approx(GOLDEN["Theta"], rel=1e-10)


@pytest.mark.parametrize("alpha,beta", AB)
def test_theta(alpha, beta):
    assert math.exp(float(tar.log_theta(jnp.float32(alpha), jnp.float32(beta)))) == pytest.approx(
        R.theta(alpha, beta), rel=1e-5)


@pytest.mark.parametrize("alpha,beta", AB)
def test_inhibition_random(alpha, beta):
    rng = np.random.default_rng(1)
    d = np.concatenate([[0.0, 1.0, 1e-6, 1e-3, 0.5, 1 - 1e-6], rng.uniform(size=500),
                        10.0 ** rng.uniform(-6, 0, size=200)]).astype(np.float32)
    got = inhibition(jnp.asarray(d), alpha, beta)
    close(got, R.inhibition(d.astype(np.float64), alpha, beta))
    assert np.all((np.asarray(got) >= -1e-6) & (np.asarray(got) <= 1 + 1e-6))


@needs_golden
def test_inhibition_golden():
    for k, v in GOLDEN["inhibition_I_of_d"].items():
        got = float(inhibition(jnp.float32(float(k)), 1.01, 9.0))
        assert abs(got - v) <= 1e-5 * abs(v) + 1e-6, (k, got, v)
        assert abs(R.inhibition(float(k)) - v) <= 1e-12, k


def test_inhibition_at_grid_distances():
    """I on the paper grid as the kernel uses it: I(ô) = 1, I ∈ [0, 1], vs the reference."""
    shape = (30, 60, 1)
    xyz = R.coords(shape)
    last = np.array([28, 31, 0])
    d = (np.linalg.norm(xyz - last, axis=-1) / R.d_max(shape)).astype(np.float32)
    got = np.asarray(inhibition(jnp.asarray(d), 1.01, 9.0))
    close(got, R.inhibition(d.astype(np.float64)))
    assert got[np.ravel_multi_index(tuple(last), shape)] == 1.0


# ---------------------------------------------------------------- U, Ω
@pytest.mark.parametrize("shape", SHAPES[:3])
@pytest.mark.parametrize("peaked", [False, True])
def test_uncertainty_omega_random(shape, peaked):
    rng = np.random.default_rng(2)
    lp = random_log_post(rng, shape, peaked)
    p = np.exp(lp.astype(np.float64))
    close(uncertainty(jnp.asarray(lp)), R.uncertainty(p))
    close(omega(jnp.asarray(lp), 7, 9), R.omega(p, 7, 9))
    close(omega(jnp.asarray(lp), 0, 3), R.omega(p, 0, 3))


def test_uncertainty_omega_extremes():
    uniform = np.full((1, N), -math.log(N), np.float32)
    assert float(uncertainty(jnp.asarray(uniform))[0]) == pytest.approx(1.0, abs=1e-6)
    assert float(omega(jnp.asarray(uniform), 7, 9)[0]) == pytest.approx(0.5, abs=1e-6)
    sure = np.full((2, N), -80.0, np.float32)
    sure[0, 7] = 0.0        # surely silicone → Ω = 1
    sure[1, 9] = 0.0        # surely wood → Ω = 0
    close(omega(jnp.asarray(sure), 7, 9), [1.0, 0.0])
    close(uncertainty(jnp.asarray(sure)), [0.0, 0.0])


@needs_golden
def test_posterior_golden():
    g = GOLDEN["posterior_example"]
    lp = jnp.log(jnp.asarray(g["p"], jnp.float32))
    assert float(uncertainty(lp)) == pytest.approx(g["U"], rel=1e-5)
    assert float(omega(lp, 7, 9)) == pytest.approx(g["Omega(a=M8,b=M10)"], rel=1e-5)
    assert R.uncertainty(g["p"]) == pytest.approx(g["U"], rel=1e-12)
    assert R.omega(np.array(g["p"]), 7, 9) == pytest.approx(g["Omega(a=M8,b=M10)"], rel=1e-12)


# ---------------------------------------------------------------- S
@pytest.mark.parametrize("shape", SHAPES)
def test_saliency_random(shape):
    rng = np.random.default_rng(3)
    for _ in range(3):
        om = random_omega(rng, shape)
        got = np.asarray(saliency(jnp.asarray(om)))
        close(got, R.saliency(om.astype(np.float64)))
        assert got.min() >= 0.0 and got.max() <= 1.0 + 1e-6


@pytest.mark.parametrize("shape", [(30, 60), (1, 1), (1, 7), (6, 1), (2, 2), (5, 9)])
def test_saliency_of_rows_is_the_padded_sobel_bit_for_bit(shape):
    """A one-voxel-thick grid's S from its flat rows (`saliency_of_rows`, what `saliency` runs)
    equals the edge-padded 2-D Sobel in every bit, alone, under vmap and with the batch on the
    minor axis: the kernels' argmax ties
    rely on S being the same bits in every layout. Ω on its 2⁻²⁰ grid (as `omega` rounds it) and
    arbitrary floats."""
    rng = np.random.default_rng(11)
    for grid in (True, False):
        om = rng.random((3,) + shape).astype(np.float32)
        if grid:
            om = np.round(om * tar.OMEGA_GRID) / tar.OMEGA_GRID
        padded = jax.vmap(lambda m: tar.saliency_of_padded(tar._edge_pad(m, 2), 2))(jnp.asarray(om))
        rows = jax.vmap(tar.saliency_of_rows)(jnp.asarray(om))
        alone = tar.saliency(jnp.asarray(om[1])[:, :, None])[:, :, 0]
        minor = tar.saliency(jnp.asarray(np.moveaxis(om, 0, -1))[:, :, None])[:, :, 0]   # (X, Y, 1, B)
        assert np.array_equal(np.asarray(rows), np.asarray(padded))
        assert np.array_equal(np.asarray(alone), np.asarray(padded[1]))
        assert np.array_equal(np.moveaxis(np.asarray(minor), -1, 0), np.asarray(padded))


def test_saliency_step_edges():
    """A unit step along each axis reaches S = 1 at the edge, 0 far from it, on a 3-D grid."""
    for ax in range(3):
        om = np.zeros((6, 7, 8), np.float32)
        idx = [slice(None)] * 3
        idx[ax] = slice(3, None)
        om[tuple(idx)] = 1.0
        got = np.asarray(saliency(jnp.asarray(om)))
        close(got, R.saliency(om))
        assert got.max() == pytest.approx(1.0)


@needs_golden
def test_saliency_golden():
    g = GOLDEN["saliency_example"]
    om = np.asarray(g["omega"], np.float32)[:, :, None]
    got = np.asarray(saliency(jnp.asarray(om)))[:, :, 0]
    close(got, np.asarray(g["S"]))
    close(R.saliency(om)[:, :, 0], np.asarray(g["S"]), rtol=1e-12, atol=1e-12)


# ---------------------------------------------------------------- Beta log-densities, score
@pytest.mark.parametrize("a,b", BETAS)
def test_log_beta_random(a, b):
    rng = np.random.default_rng(4)
    # float32 cannot hold 1 − 1e-6 (it rounds to 0.99999899864), so random points stay ≤ 1 − 1e-5
    x = np.concatenate([[1e-6, 1e-5, 0.5, 1 - 1e-5], rng.uniform(1e-5, 1 - 1e-5, size=500),
                        10.0 ** rng.uniform(-6, -1, size=100)]).astype(np.float32)
    close(log_beta(jnp.asarray(x), a, b), R.log_beta(x.astype(np.float64), a, b))


#: In float32 the upper clip bound 1 − 1e-6 rounds to 0.99999899864, whose complement is
#: 1.0014e-6: log_beta clips 1 − x itself, so log Beta(1, 2.5) at I = 1 (ô, and every voxel with
#: I ≥ 0.999999) is log(2.5) + 1.5·log(1e-6) = −19.8070, as the float64 reading.


@pytest.mark.parametrize("a,b", BETAS)
def test_log_beta_lower_clipping(a, b):
    """Maps at or below 0 (e.g. S = 0 on a plateau) are read at the clip bound 1e-6."""
    got = np.asarray(log_beta(jnp.asarray([0.0, -0.5, 1e-7], jnp.float32), a, b))
    close(got, R.log_beta([0.0, -0.5, 1e-7], a, b))


@pytest.mark.parametrize("a,b", [(a, b)
                                 for a, b in BETAS])
def test_log_beta_upper_clipping(a, b):
    """Maps at or above 1 (e.g. I(ô) = 1) are read at the clip bound 1 − 1e-6."""
    got = np.asarray(log_beta(jnp.asarray([1.0, 2.0], jnp.float32), a, b))
    close(got, R.log_beta([1.0, 2.0], a, b))


GOLDEN_BETAS = {"I(1,2.5)": (1.0, 2.5), "U(4,1)": (4.0, 1.0), "S(3,1)": (3.0, 1.0)}


@needs_golden
@pytest.mark.parametrize("x,key", [
    (x, k)
    for x in ["1e-06", "0.1", "0.5", "0.9", "0.999999"] for k in GOLDEN_BETAS])
def test_log_beta_golden(x, key):
    # the end points are reached as the clip bounds of 0 and 1 (float32 cannot hold 1 − 1e-6 itself)
    arg = {"1e-06": 0.0, "0.999999": 1.0}.get(x, float(x))
    a, b = GOLDEN_BETAS[key]
    want = GOLDEN["log_beta"][x][key]
    assert R.log_beta(float(x), a, b) == pytest.approx(want, rel=1e-12)
    got = float(log_beta(jnp.float32(arg), a, b))
    assert abs(got - want) <= 1e-5 * abs(want) + 1e-6, (x, key, got, want)


@pytest.mark.parametrize("shape", SHAPES[:3])
def test_log_target_posterior_random(shape):
    rng = np.random.default_rng(5)
    I, U, S = (rng.uniform(1e-5, 1 - 1e-5, size=shape).astype(np.float32) for _ in range(3))
    S[rng.uniform(size=shape) < 0.3] = 0.0        # plateaus: no saliency
    for params in (ExploreParams(), ExploreParams(beta_I_b=1.7, beta_U_a=2.0, beta_S_a=1.5, beta_S_b=1.2)):
        got = log_target_posterior(jnp.asarray(I), jnp.asarray(U), jnp.asarray(S), params.as_arrays())
        close(got, R.score(I.astype(np.float64), U.astype(np.float64), S.astype(np.float64), params))


# ---------------------------------------------------------------- argmax, ties
def test_select_target_random_maps():
    rng = np.random.default_rng(6)
    for shape in SHAPES:
        for _ in range(5):
            s = rng.normal(size=shape).astype(np.float32)
            assert int(select_target(jnp.asarray(s))) == R.argmax_first(s)


def test_select_target_ties_lowest_flat_index():
    rng = np.random.default_rng(7)
    for shape in [(30, 60, 1), (7, 8, 5)]:
        s = np.round(rng.normal(size=shape), 0).astype(np.float32)   # many ties
        idx = int(select_target(jnp.asarray(s)))
        assert idx == R.argmax_first(s) == int(np.argmax(s.reshape(-1)))
        s[:] = -3.0                                                    # all tied → index 0
        assert int(select_target(jnp.asarray(s))) == 0
    one = np.zeros((1, 1, 1), np.float32)
    assert int(select_target(jnp.asarray(one))) == 0
    assert int(select_target(jnp.asarray(one), jax.random.key(0))) == 0


def test_select_target_random_tie_among_maxima():
    shape = (7, 8, 5)
    s = np.full(shape, -1.0, np.float32).reshape(-1)
    tied = np.array([3, 100, 101, 279])
    s[tied] = 2.5
    s[50] = 2.4999998                                   # one float32 ulp below the maximum
    s = s.reshape(shape)
    keys = jax.random.split(jax.random.key(11), 200)
    picks = np.asarray(jax.jit(jax.vmap(lambda k: tar.select_target(jnp.asarray(s), k)))(keys))
    assert set(picks.tolist()) <= set(tied.tolist())
    counts = np.array([(picks == t).sum() for t in tied])
    # uniform over 4: each ~50 of 200; 20..80 holds with probability > 1 − 1e-5
    assert counts.min() >= 20 and counts.max() <= 80, counts
    # a unique maximum is picked whatever the key
    s2 = s.copy().reshape(-1)
    s2[101] = 3.0
    picks2 = np.asarray(jax.jit(jax.vmap(lambda k: tar.select_target(jnp.asarray(s2.reshape(shape)), k)))(keys[:20]))
    assert np.all(picks2 == 101)


# ---------------------------------------------------------------- jit / vmap invariance
def _fns():
    p = ExploreParams().as_arrays()
    return {
        "inhibition": (lambda d: tar.inhibition(d, p.alpha, p.beta), "d"),
        "uncertainty": (tar.uncertainty, "lp"),
        "omega": (lambda lp: tar.omega(lp, 7, 9), "lp"),
        "saliency": (tar.saliency, "om"),
        "log_beta": (lambda x: tar.log_beta(x, p.beta_I_a, p.beta_I_b), "x"),
        "log_target_posterior": (lambda x: tar.log_target_posterior(x, x * 0.5, 1.0 - x, p), "x"),
        "select_target": (tar.select_target, "x"),
        "select_target_key": (lambda x: tar.select_target(jnp.round(x * 3.0), jax.random.key(3)), "x"),
    }


def _inputs(kind, rng, shape, n=None):
    lead = () if n is None else (n,)
    if kind == "lp":
        return random_log_post(rng, lead + shape, peaked=True)
    if kind == "om":
        return random_omega(rng, lead + shape)
    return rng.uniform(size=lead + shape).astype(np.float32)


#: Floating maths is not bitwise stable under XLA CPU: jit fuses and vmap re-vectorises exp/log
#: and the reductions (measured: 1–8 ulps, e.g. U of a batch vs a loop), so those are held to
#: 2e-6 relative; the saliency (adds only) and argmax must be bitwise equal.
EXACT_JIT = {"saliency", "select_target", "select_target_key"}


@pytest.mark.parametrize("name", list(_fns()))
def test_jit_and_vmap_invariance(name):
    f, kind = _fns()[name]
    rng = np.random.default_rng(8)
    shape = (7, 8, 5) if kind != "om" else (30, 60, 1)
    x = jnp.asarray(_inputs(kind, rng, shape))
    jf = jax.jit(f)
    same = np.testing.assert_array_equal if name in EXACT_JIT else partial(
        np.testing.assert_allclose, rtol=2e-6, atol=1e-6)
    same(np.asarray(jf(x)), np.asarray(f(x)))
    xs = jnp.asarray(_inputs(kind, rng, shape, n=3))
    same(np.asarray(jax.vmap(f)(xs)), np.stack([np.asarray(f(xs[i])) for i in range(3)]))
    same(np.asarray(jax.jit(jax.vmap(f))(xs)), np.stack([np.asarray(jf(xs[i])) for i in range(3)]))
