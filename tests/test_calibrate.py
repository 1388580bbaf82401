"""Calibration of the material table against the paper's Table I (hapjax.studies.calibrate)."""

import numpy as np
import pytest

from hapjax.model.materials import default_table, default_table_metadata, load_table
from hapjax.studies import calibrate

# Targets of the calibration, stated for the exact model at 4000 trials per material.
TARGET_TV = 0.05
TARGET_RECOGNITION_PP = 2.0


@pytest.fixture(scope="module")
def default_eval():
    # 1000 trials per material keeps this test at a few seconds. Sampling error at 1000 trials:
    # a k=0 row (3-6 non-zero cells) drawn 1000 times sits ~0.02 TV from its own mean, which adds
    # to the (mostly orthogonal) model-paper difference roughly in quadrature: sqrt(0.04² +
    # 0.02²) - 0.04 ≈ 0.005 on the mean TV, whose own seed-to-seed spread over 10 rows is ~0.003.
    # Hence +0.01 on the TV bound. The average recognition over 10 000 trials has a standard
    # error of sqrt(0.2/10 000) ≈ 0.45 pp, hence +1 pp (> 2 s.e.) on the recognition bound.
    return calibrate.evaluate_table(default_table(), trials_per_material=1000, seed=12345)


def test_default_table_reproduces_paper_tables(default_eval):
    ev = default_eval
    assert ev["counts_k0"].sum(axis=1).tolist() == [1000] * 10
    assert ev["mean_tv_k0"] <= TARGET_TV + 0.01, ev["tv_k0"]
    assert ev["mean_tv_k4"] <= TARGET_TV + 0.01, ev["tv_k4"]
    assert abs(ev["recognition_k0"] - ev["paper_recognition_k0"]) * 100 <= TARGET_RECOGNITION_PP + 1
    assert abs(ev["recognition_k4"] - ev["paper_recognition_k4"]) * 100 <= TARGET_RECOGNITION_PP + 1
    assert ev["paper_recognition_k0"] == pytest.approx(0.6955)
    assert ev["paper_recognition_k4"] == pytest.approx(0.91175)


def test_default_table_is_physically_plausible_and_documented():
    t = default_table()
    for mu, sigma in ((t.mu_E, t.sigma_E), (t.mu_C, t.sigma_C)):
        ratio = np.asarray(sigma) / np.asarray(mu)
        assert np.all(np.asarray(mu) > 0)
        # The fit's soft penalty bounds σ/μ to [0.01, 10]; allow its small overshoot.
        assert np.all((ratio > 0.009) & (ratio < 11.0)), ratio
    meta = default_table_metadata()
    res = meta["fit"]["residual"]
    assert res["trials_per_material"] >= 4000
    assert res["mean_tv_k0"] <= TARGET_TV and res["mean_tv_k4"] <= TARGET_TV
    assert abs(res["recognition_k0"] - res["paper_recognition_k0"]) * 100 <= TARGET_RECOGNITION_PP
    assert abs(res["recognition_k4"] - res["paper_recognition_k4"]) * 100 <= TARGET_RECOGNITION_PP


def test_surrogate_matches_exact_model(default_eval):
    # The fit's K-sample sufficient-statistic surrogate (hard argmax on Sobol points) must
    # estimate the same rows as the exact per-sample simulation.
    t = default_table()
    theta = np.stack([np.log(t.mu_E), np.log(t.sigma_E / t.mu_E),
                      np.log(t.mu_C), np.log(t.sigma_C / t.mu_C)], axis=1).astype(np.float32)
    f1, f5 = calibrate._common_random_numbers(8192, 0, 9)
    h1, h5 = calibrate._hard_rows(theta, f1, f5, np.float32(0.5))
    # Both are estimates (8192 QMC points vs 1000 trials), so allow the 1000-trial noise.
    assert calibrate.row_tv(np.asarray(h1), default_eval["counts_k0"]).mean() < 0.03
    assert calibrate.row_tv(np.asarray(h5), default_eval["counts_k4"]).mean() < 0.02


@pytest.mark.slow  # a real calibration twice; the shipped table's reproduction stays in the default run
def test_fit_is_deterministic_and_round_trips(tmp_path):
    cheap = dict(n_angles=1, screen_steps=40, screen_points=256, refine_steps=40,
                 refine_points=256, n_refine=1, select_points=1024, eval_trials=50)
    t1, info1 = calibrate.fit_table(seed=3, **cheap)
    t2, info2 = calibrate.fit_table(seed=3, **cheap)
    for k in ("mu_E", "sigma_E", "mu_C", "sigma_C"):
        a, b = np.asarray(getattr(t1, k)), np.asarray(getattr(t2, k))
        assert a.dtype == np.float32
        assert np.array_equal(a, b), k
        assert np.all(np.isfinite(a)) and np.all(a > 0)
    assert info1["final_loss"] == info2["final_loss"]
    assert info1["residual"] == info2["residual"]

    path = tmp_path / "fit.yaml"
    calibrate.write_table(t1, info1, path)
    back = load_table(path)
    assert back.names == t1.names
    for k in ("mu_E", "sigma_E", "mu_C", "sigma_C"):
        assert np.array_equal(np.asarray(getattr(back, k)), np.asarray(getattr(t1, k))), k
    import yaml

    doc = yaml.safe_load(path.read_text())
    assert doc["fit"]["seed"] == 3 and doc["fit"]["optimizer"].startswith("optax.adam")
    assert set(doc["fit"]["residual"]) >= {"mean_tv_k0", "mean_tv_k4", "recognition_k0",
                                           "recognition_k4"}
