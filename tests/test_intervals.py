"""The one interval rule (hapjax.studies.intervals): in range, t-like far from bounds, one Wilson."""

import math

import numpy as np
import pytest
from scipy.stats import t as student

from hapjax.studies import intervals as iv
from hapjax.studies.confusion import wilson_interval
from hapjax.studies.sweep import wilson as sweep_wilson


def test_wilson_one_rule_everywhere():
    k, n = np.array([0, 1, 37, 99, 100]), 100
    lo, hi = iv.wilson(k, n)
    clo, chi = wilson_interval(k, n)
    np.testing.assert_array_equal(lo, clo)
    np.testing.assert_array_equal(hi, chi)
    for i, kk in enumerate(k):
        assert sweep_wilson(int(kk), n) == (lo[i], hi[i])
    assert lo[0] == 0.0 and hi[-1] == 1.0
    assert np.all((0 <= lo) & (lo <= k / n) & (k / n <= hi) & (hi <= 1))
    assert iv.wilson(0, 0) == (0.0, 1.0)


def test_t_quantile_is_scipys_bit_for_bit():
    """The shipped table (`hapjax/data/t975.npy`) and the fallback beyond it are SciPy's t.ppf."""
    df = np.arange(1, iv.T975_MAX_DF + 1)
    assert np.load(iv.T975_FILE).tobytes() == student.ppf(0.975, df).astype(np.float64).tobytes()
    for n in (2, 3, 8, 1000, iv.T975_MAX_DF + 1, iv.T975_MAX_DF + 2, 123_457):
        assert iv.t_quantile(n) == float(student.ppf(0.975, n - 1)), n


def test_unbounded_is_student_t():
    rng = np.random.default_rng(0)
    x = rng.normal(3.0, 2.0, 25)
    d = iv.describe(x)
    h = student.ppf(0.975, 24) * np.std(x, ddof=1) / 5
    assert d["lo"] == pytest.approx(x.mean() - h) and d["hi"] == pytest.approx(x.mean() + h)


def test_bounded_intervals_stay_in_range():
    # the cases: l just under its horizon of 100, Γ/l near 0
    lo, hi = iv.mean_interval(10, 99.99, 0.03, *iv.metric_range("l", 100))
    assert 0 <= lo < 99.99 < hi <= 100
    lo, hi = iv.mean_interval(5, 0.03, 0.06, *iv.metric_range("gamma_per_l"))
    assert 0 < lo < 0.03 < hi
    # a mean on its bound: every value on it, the interval is that value
    assert iv.mean_interval(10, 100.0, 0.0, 0, 100) == (100.0, 100.0)
    assert iv.describe(np.zeros(7), 0, None)["lo"] == 0.0


def test_far_from_bounds_close_to_t():
    t_lo, t_hi = iv.mean_interval(400, 50.0, 5.0)
    lo, hi = iv.mean_interval(400, 50.0, 5.0, 0, 100)
    assert math.isclose(lo, t_lo, rel_tol=1e-4) and math.isclose(hi, t_hi, rel_tol=1e-4)
    lo, hi = iv.mean_interval(400, 50.0, 5.0, 0, None)
    assert math.isclose(lo, t_lo, rel_tol=1e-3) and math.isclose(hi, t_hi, rel_tol=1e-3)


def test_coverage_near_bound():
    """Γ/l-like skewed data near 0: the log-t interval covers the true mean about 95 % of the
    time and never goes below 0."""
    rng = np.random.default_rng(1)
    true_mean, hits = 0.05, 0
    for _ in range(2000):
        x = rng.exponential(true_mean, 30)
        d = iv.describe(x, 0, None)
        hits += d["lo"] <= true_mean <= d["hi"]
        assert d["lo"] >= 0
    assert 0.90 < hits / 2000 < 0.99


def test_fewer_than_two_values():
    assert iv.mean_interval(1, 3.0, None) == (None, None)
    assert iv.describe([2.0])["lo"] is None

