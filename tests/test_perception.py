"""π_per against an independent NumPy/SciPy reference, and the batching laws of the classifier.

Reference: scipy.stats.norm.logpdf for log P(e|M) + log P(c|M), scipy.special.logsumexp for
the posterior, np.argmax (first maximum) for the MAP, all in float64.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.special import logsumexp
from scipy.stats import norm

from hapjax.engine import classify
from hapjax.engine import rng as hrng
from hapjax.model import perception as per
from hapjax.model.materials import MaterialTable
from hapjax.studies import confusion as cf

RTOL = 1e-5
B = 1024  # one trial-batch shape shared by most tests: fewer compiles


# ------------------------------------------------------------------------------ reference

def ref_log_likelihood(p: dict, e, c) -> np.ndarray:
    """(..., N) log N(e; μ_E, σ_E) + log N(c; μ_C, σ_C) for samples e, c of shape (...)."""
    e = np.asarray(e, np.float64)[..., None]
    c = np.asarray(c, np.float64)[..., None]
    return norm.logpdf(e, p["mu_E"], p["sigma_E"]) + norm.logpdf(c, p["mu_C"], p["sigma_C"])


def ref_log_posterior(p: dict, e, c) -> np.ndarray:
    """(N,) normalised log posterior after the K samples e, c (uniform prior)."""
    ll = ref_log_likelihood(p, e, c).sum(0)
    return ll - logsumexp(ll)


def ref_decisions(p: dict, e, c) -> tuple[np.ndarray, np.ndarray]:
    """MAP after 1..K samples for samples (..., K): decisions (..., K) and the top-2 gap."""
    cum = np.cumsum(ref_log_likelihood(p, e, c), axis=-2)  # (..., K, N)
    srt = np.sort(cum, axis=-1)
    return np.argmax(cum, axis=-1), srt[..., -1] - srt[..., -2]


def random_table(rng: np.random.Generator, n: int = 10) -> MaterialTable:
    mu_E = rng.uniform(0.1, 10.0, n)
    mu_C = rng.uniform(0.1, 10.0, n)
    return MaterialTable(mu_E=jnp.asarray(mu_E, jnp.float32),
                         sigma_E=jnp.asarray(mu_E * rng.uniform(0.05, 0.8, n), jnp.float32),
                         mu_C=jnp.asarray(mu_C, jnp.float32),
                         sigma_C=jnp.asarray(mu_C * rng.uniform(0.05, 0.8, n), jnp.float32),
                         names=tuple(f"m{i}" for i in range(n)))


def as64(table: MaterialTable) -> dict:
    return table.as_numpy()


def random_samples(rng, table, shape):
    p = as64(table)
    m = rng.integers(0, table.n, shape)
    e = p["mu_E"][m] + p["sigma_E"][m] * 2.0 * rng.standard_normal(shape)
    c = p["mu_C"][m] + p["sigma_C"][m] * 2.0 * rng.standard_normal(shape)
    return e.astype(np.float32), c.astype(np.float32)


def trial_keys(n, seed=0):
    base = jax.random.key(seed)
    return jax.vmap(lambda i: jax.random.fold_in(base, i))(jnp.arange(n))


# Few distinct shapes (N, K) so the jitted functions compile a handful of times only.
tables = st.builds(lambda s, n: random_table(np.random.default_rng(s), n),
                   st.integers(0, 2**32 - 1), st.sampled_from([3, 10]))
hyp = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
log_likelihood_batch = jax.jit(jax.vmap(per.log_likelihood, in_axes=(None, 0, 0)))
log_posterior = jax.jit(per.log_posterior)


# ------------------------------------------------------------------------------ lock-step with the reference

@hyp
@given(table=tables, seed=st.integers(0, 2**32 - 1))
def test_log_likelihood_matches_scipy(table, seed):
    rng = np.random.default_rng(seed)
    e, c = random_samples(rng, table, (16,))
    ours = np.asarray(log_likelihood_batch(table, jnp.asarray(e), jnp.asarray(c)))
    ref = ref_log_likelihood(as64(table), e, c)
    np.testing.assert_allclose(ours, ref, rtol=RTOL, atol=RTOL)


@hyp
@given(table=tables, seed=st.integers(0, 2**32 - 1), k=st.sampled_from([1, 2, 5]))
def test_log_posterior_after_k_samples_matches_scipy(table, seed, k):
    rng = np.random.default_rng(seed)
    e, c = random_samples(rng, table, (k,))
    ours = np.asarray(log_posterior(table, jnp.asarray(e), jnp.asarray(c)))
    ref = ref_log_posterior(as64(table), e, c)
    np.testing.assert_allclose(ours, ref, rtol=RTOL, atol=RTOL)
    np.testing.assert_allclose(np.exp(ours).sum(), 1.0, rtol=1e-5)
    gap = np.sort(ref)[-1] - np.sort(ref)[-2]
    if gap > 1e-3:  # float32 vs float64 may only disagree on near-ties
        assert int(per.map_decision(jnp.asarray(ours))) == int(np.argmax(ref))


def test_map_ties_go_to_lowest_index():
    assert int(per.map_decision(jnp.asarray([0.0, -1.0, 2.0, 2.0]))) == 2
    assert int(per.map_decision(jnp.asarray([-jnp.inf, -3.0, -3.0]))) == 1
    # A table whose M2 and M4 are identical: M4 (index 3) can never be decided, only M2.
    t = MaterialTable(mu_E=jnp.asarray([1.0, 2.0, 3.0, 2.0]), sigma_E=jnp.asarray([0.5, 0.7, 0.5, 0.7]),
                      mu_C=jnp.asarray([1.0, 5.0, 2.0, 5.0]), sigma_C=jnp.asarray([0.5, 1.0, 0.5, 1.0]),
                      names=("a", "b", "c", "d"))
    d = np.asarray(classify.classify_batch(t, jnp.full((B,), 3, jnp.int32), jnp.zeros(B), trial_keys(B), 5))
    assert not np.any(d == 3) and np.mean(d == 1) > 0.5
    e, c = random_samples(np.random.default_rng(1), t, (200,))
    for a_, c_ in zip(e[:20], c[:20]):
        assert int(per.map_decision(per.log_likelihood(t, a_, c_))) != 3


def test_classify_batch_matches_reference_on_random_tables():
    """Decisions = reference MAP on the normals jax.random.normal(key, (K, 2)) of each trial."""
    rng = np.random.default_rng(0)
    b, k = B, 5
    for rep in range(4):
        table = random_table(rng, 10)
        mats = rng.integers(0, 10, b).astype(np.int32)
        noise = rng.choice([0.0, 0.25, 0.5, 1.0], b).astype(np.float32)
        keys = trial_keys(b, seed=rep)
        ours = np.asarray(classify.classify_batch(table, jnp.asarray(mats), jnp.asarray(noise), keys, k))
        z = np.asarray(jax.vmap(lambda kk: jax.random.normal(kk, (k, 2)))(keys), np.float64)  # (B, K, 2)
        p = as64(table)
        mu_E, mu_C = p["mu_E"][mats][:, None], p["mu_C"][mats][:, None]
        nz = noise.astype(np.float64)[:, None]
        e = mu_E + np.sqrt(p["sigma_E"][mats][:, None] ** 2 + (nz * mu_E) ** 2) * z[..., 0]
        c = mu_C + np.sqrt(p["sigma_C"][mats][:, None] ** 2 + (nz * mu_C) ** 2) * z[..., 1]
        ref, gap = ref_decisions(p, e, c)
        differ = ours != ref
        assert np.all(gap[differ] < 1e-3 * np.maximum(1.0, np.abs(ref_log_likelihood(p, e, c)).max())), \
            "decisions differ away from a near-tie"
        assert differ.mean() < 1e-3
        assert ours.dtype == np.int32 and ours.shape == (b, k)


def test_sense_is_the_noisy_gaussian():
    """sense(key) = μ + sqrt(σ² + λ²μ²)·z with z = normal(key, (2,)): the SPEC's e' = e + q."""
    t = random_table(np.random.default_rng(3), 10)
    keys = trial_keys(64)
    for m, lam in ((0, 0.0), (4, 0.5), (9, 1.0)):
        s = np.asarray(jax.vmap(lambda kk, m=m, lam=lam: per.sense(kk, t, m, lam))(keys), np.float64)
        z = np.asarray(jax.vmap(lambda kk: jax.random.normal(kk, (2,)))(keys), np.float64)
        p = as64(t)
        sE = np.sqrt(p["sigma_E"][m] ** 2 + (lam * p["mu_E"][m]) ** 2)
        sC = np.sqrt(p["sigma_C"][m] ** 2 + (lam * p["mu_C"][m]) ** 2)
        np.testing.assert_allclose(s[:, 0], p["mu_E"][m] + sE * z[:, 0], rtol=RTOL, atol=RTOL)
        np.testing.assert_allclose(s[:, 1], p["mu_C"][m] + sC * z[:, 1], rtol=RTOL, atol=RTOL)


def test_threefry_helpers_are_bit_identical_to_jax_random():
    keys = trial_keys(257, seed=11)
    kd = jax.random.key_data(keys)
    data = jnp.asarray(np.arange(257, dtype=np.uint32) * np.uint32(2654435761))
    ref = jax.random.key_data(jax.vmap(jax.random.fold_in)(keys, data))
    assert np.array_equal(np.asarray(jax.jit(hrng.fold_in_data)(kd, data)), np.asarray(ref))
    if jax.config.jax_threefry_partitionable:  # the default since JAX 0.5
        z = jax.jit(hrng.trial_normals, static_argnums=1)(kd, 7)
        ref = jax.vmap(lambda kk: jax.random.normal(kk, (7, 2)))(keys)
        assert np.array_equal(np.asarray(jnp.transpose(z, (2, 0, 1))), np.asarray(ref))


def test_float_divmod_is_exact_for_trial_indices():
    rng = np.random.default_rng(12)
    f = jax.jit(classify._divmod)
    for d in (1, 2, 3, 7, 400, 1000, 4097, 99991, 1 << 20, cf.MAX_TRIALS):
        i = np.concatenate([rng.integers(0, min(2**31 - 1, 64 * d), 5000), [0, d - 1, d, 10 * d - 1, 10 * d]])
        i = i[i < 2**31].astype(np.int32)
        q, r = f(jnp.asarray(i), jnp.int32(d))
        assert np.array_equal(np.asarray(q), i // d) and np.array_equal(np.asarray(r), i % d), d


def test_raw_uint32_keys_equal_typed_keys():
    t = random_table(np.random.default_rng(4))
    keys = trial_keys(B)
    m = jnp.arange(B, dtype=jnp.int32) % 10
    a = classify.classify_batch(t, m, jnp.full(B, 0.5), keys, 5)
    b = classify.classify_batch(t, m, jnp.full(B, 0.5), jax.random.key_data(keys), 5)
    assert np.array_equal(np.asarray(a), np.asarray(b))


# ------------------------------------------------------------------------------ jit, vmap, prefix, chunks

def test_jit_equals_eager():
    rng = np.random.default_rng(5)
    t = random_table(rng)
    e, c = random_samples(rng, t, (5,))
    for f, args in ((per.log_likelihood, (t, e[0], c[0])), (per.log_posterior, (t, jnp.asarray(e), jnp.asarray(c)))):
        np.testing.assert_allclose(np.asarray(jax.jit(f)(*args)), np.asarray(f(*args)), rtol=1e-6, atol=1e-6)
    key = jax.random.key(3)
    np.testing.assert_allclose(np.asarray(jax.jit(per.sense)(key, t, 2, 0.5)),
                               np.asarray(per.sense(key, t, 2, 0.5)), rtol=1e-6)
    tr = jax.jit(per.classify_trial, static_argnums=4)(key, t, 3, 0.5, 5)
    assert np.array_equal(np.asarray(tr), np.asarray(per.classify_trial(key, t, 3, 0.5, 5)))
    # classify_batch runs as jitted kernels; traced whole under one jit it gives the same decisions
    keys = trial_keys(B)
    m = jnp.asarray(rng.integers(0, 10, B), jnp.int32)
    lam = jnp.full((B,), 0.5)
    whole = jax.jit(classify.classify_batch, static_argnums=4)(t, m, lam, keys, 5)
    assert np.array_equal(np.asarray(whole), np.asarray(classify.classify_batch(t, m, lam, keys, 5)))


def test_vmap_equals_stacked_unbatched_calls():
    rng = np.random.default_rng(6)
    t = random_table(rng)
    n = 8
    keys = trial_keys(n, seed=2)
    mats = jnp.asarray(rng.integers(0, 10, n), jnp.int32)
    lam = jnp.asarray(rng.choice([0.0, 0.5, 1.0], n), jnp.float32)
    e, c = random_samples(rng, t, (n,))
    sense, trial = jax.jit(per.sense), jax.jit(per.classify_trial, static_argnums=4)
    ll = jax.jit(per.log_likelihood)
    # log_likelihood over samples
    v = log_likelihood_batch(t, jnp.asarray(e), jnp.asarray(c))
    s = jnp.stack([ll(t, a, b) for a, b in zip(e, c)])
    np.testing.assert_allclose(np.asarray(v), np.asarray(s), rtol=1e-6, atol=1e-6)
    # sense and classify_trial over keys, materials and noise together
    v = jax.jit(jax.vmap(per.sense, in_axes=(0, None, 0, 0)))(keys, t, mats, lam)
    s = jnp.stack([sense(keys[i], t, mats[i], lam[i]) for i in range(n)])
    np.testing.assert_allclose(np.asarray(v), np.asarray(s), rtol=1e-6)
    v = jax.jit(jax.vmap(per.classify_trial, in_axes=(0, None, 0, 0, None)), static_argnums=4)(
        keys, t, mats, lam, 4)
    s = jnp.stack([trial(keys[i], t, mats[i], lam[i], 4) for i in range(n)])
    assert np.array_equal(np.asarray(v), np.asarray(s))
    # classify_batch: a batch (per-trial materials and noise) is the stack of one-trial batches
    v = np.asarray(classify.classify_batch(t, mats, lam, keys, 4))
    s = np.concatenate([np.asarray(classify.classify_batch(t, mats[i:i + 1], lam[i:i + 1], keys[i:i + 1], 4))
                        for i in range(n)])
    assert np.array_equal(v, s)


def test_prefix_property_decisions_do_not_depend_on_n_samples():
    rng = np.random.default_rng(7)
    t = random_table(rng)
    keys = trial_keys(B, seed=9)
    mats = jnp.asarray(rng.integers(0, 10, B), jnp.int32)
    lam = jnp.full((B,), 0.5)
    full = np.asarray(classify.classify_batch(t, mats, lam, keys, 8))
    for k in (1, 5):
        assert np.array_equal(np.asarray(classify.classify_batch(t, mats, lam, keys, k)), full[:, :k])
    a = cf.confusion_counts(t, 50, samples=(1, 5), noises=(0.5,), seed=1)
    b = cf.confusion_counts(t, 50, samples=(3, 1), noises=(0.5,), seed=1)
    assert np.array_equal(a[:, 0], b[:, 1])


def test_confusion_counts_do_not_depend_on_chunking():
    t = random_table(np.random.default_rng(8))
    ref = cf.confusion_counts(t, 50, samples=(1, 5), noises=(0.5, 1.0), seed=4)  # one chunk of 512
    for chunk in (7,):  # 7 divides neither 50 nor 500: a ragged last chunk
        assert np.array_equal(cf.confusion_counts(t, 50, samples=(1, 5), noises=(0.5, 1.0), seed=4,
                                                  chunk=chunk), ref)
    assert ref.shape == (2, 2, 10, 10) and np.all(ref.sum(-1) == 50)


def test_noise_levels_compile_once():
    t = random_table(np.random.default_rng(9))
    kernels = (classify._trial_keys_kernel, classify._bits_kernel, classify._normal_kernel, classify._cells_kernel)
    before = [k._cache_size() for k in kernels]
    cf.confusion_counts(t, 30, samples=(1, 5), noises=(0.0, 0.3, 0.6, 2.0), seed=0, chunk=97)
    assert [k._cache_size() - b for k, b in zip(kernels, before)] == [1, 1, 1, 1]


@pytest.mark.parametrize("bad", [dict(trials=0), dict(trials=-3), dict(samples=(0,)), dict(samples=()),
                                 dict(samples=(1, 1)), dict(noises=(-0.1,)), dict(noises=(float("nan"),)),
                                 dict(seed=-1), dict(chunk=0), dict(trials=2.5)])
def test_confusion_counts_rejects_bad_settings(bad):
    from hapjax.errors import HapjaxError

    kw = dict(trials=10, samples=(1, 5), noises=(0.5,), seed=0, chunk=64) | bad
    with pytest.raises(HapjaxError):
        cf.confusion_counts(random_table(np.random.default_rng(0)), **kw)
