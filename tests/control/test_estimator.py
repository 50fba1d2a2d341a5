"""The constant-velocity Kalman filter against what its model says independently: the discrete Riccati
equation's steady state (scipy), a Monte Carlo over seeds of targets drawn from the model itself, the
closed-form growth of P without measurements; and its bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg

from evservo.control.estimator import ConstantVelocityKF, EstimatorConfig

DT_S = 1e-3  # the DVS packet period (s)
Q_M2_S3 = 0.05  # the default white-acceleration density (m²/s³)
SIGMA_M = 5 * 0.54 / 112.5  # 5 DVS px at the top's 0.54 m depth, f = 112.5 px: 24 mm


def model(dt, q):
    F = np.array([[1.0, dt], [0.0, 1.0]])
    Q = q * np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]])
    return F, Q


def riccati_posterior(dt, q, sigma):
    """The steady-state posterior covariance from scipy's DARE solution (the prior's), then one update."""
    F, Q = model(dt, q)
    H = np.array([[1.0, 0.0]])
    prior = scipy.linalg.solve_discrete_are(F.T, H.T, Q, np.array([[sigma**2]]))
    return prior - np.outer(prior[:, 0], prior[0, :]) / (prior[0, 0] + sigma**2)


def test_steady_state_covariance_is_the_riccati_solution():
    kf = ConstantVelocityKF(Q_M2_S3)
    for _ in range(5000):  # the filter converges in ~1/(bandwidth 17 rad/s × 1 ms) ≈ 60 steps; far beyond
        kf.predict(DT_S)
        kf.update(np.zeros(2), SIGMA_M)
    expected = riccati_posterior(DT_S, Q_M2_S3, SIGMA_M)
    np.testing.assert_allclose(kf.P, expected, rtol=1e-6)
    # the figure the defaults give: velocity σ 0.064 m/s, position σ 3.7 mm (σ 5 DVS px, 1 kHz)
    assert math.sqrt(expected[1, 1]) == pytest.approx(0.064, abs=0.001)


def test_velocity_error_over_seeds_matches_the_filters_own_covariance():
    """Targets drawn from the model (white acceleration of density q), measured with σ at 100 Hz (the
    filter settles in ~10 steps there: bandwidth (q / σ²dt)^¼ ≈ 10 rad/s): after 100 updates the
    filter's velocity errors over 200 seeds × 2 axes have the variance its own P says."""
    dt = 0.01
    F, Q = model(dt, Q_M2_S3)
    chol = np.linalg.cholesky(Q)
    errors, predicted = [], None
    for seed in range(200):
        rng = np.random.default_rng(seed)
        truth = np.array([[0.1, -0.2], [0.3, -0.1]])  # rows: position (m), velocity (m/s), columns x, y
        kf = ConstantVelocityKF(Q_M2_S3)
        kf.update(truth[0] + rng.normal(0, SIGMA_M, 2), SIGMA_M)
        for _ in range(100):
            truth = F @ truth + chol @ rng.standard_normal((2, 2))
            kf.predict(dt)
            kf.update(truth[0] + rng.normal(0, SIGMA_M, 2), SIGMA_M)
        errors.append(kf.velocity - truth[1])
        predicted = kf.P
    e = np.concatenate(errors)
    ratio = np.mean(e**2) / predicted[1, 1]
    # 400 samples of a χ²: the ratio's σ is sqrt(2/400) = 0.071; ±0.3 is over 4σ
    assert 0.7 < ratio < 1.3, f"velocity error variance / P_vv = {ratio:.3f}"
    assert abs(np.mean(e)) < 4 * math.sqrt(predicted[1, 1] / e.size)  # unbiased


def test_a_constant_velocity_target_converges_to_its_velocity():
    """No process noise in the truth: after 1000 updates at 1 kHz with σ 24 mm the velocity error is
    within 3 σ of the filter's own P (σ_v = 0.064 m/s), and far below the start's 0.32 m/s."""
    rng = np.random.default_rng(7)
    v = np.array([0.3, -0.1])
    kf = ConstantVelocityKF(Q_M2_S3)
    for k in range(1001):
        if k:
            kf.predict(DT_S)
        kf.update(np.array([0.2, 0.1]) + v * k * DT_S + rng.normal(0, SIGMA_M, 2), SIGMA_M)
    err = np.linalg.norm(kf.velocity - v)
    assert err < 3 * math.sqrt(2 * kf.P[1, 1])
    assert err < 0.5 * np.linalg.norm(v)


def test_prediction_without_measurements_grows_p_as_the_model_says():
    kf = ConstantVelocityKF(Q_M2_S3)
    for _ in range(200):
        kf.predict(DT_S)
        kf.update(np.zeros(2), SIGMA_M)
    P0, x0 = kf.P.copy(), kf.x.copy()
    gap = 0.05
    for _ in range(50):  # 50 packets without features
        kf.predict(DT_S)
    # closed form over the whole gap at once: F(t) P F(t)ᵀ + Q(t)
    t = gap
    expected = np.array(
        [
            [
                P0[0, 0] + 2 * t * P0[0, 1] + t**2 * P0[1, 1] + Q_M2_S3 * t**3 / 3,
                P0[0, 1] + t * P0[1, 1] + Q_M2_S3 * t**2 / 2,
            ],
            [P0[0, 1] + t * P0[1, 1] + Q_M2_S3 * t**2 / 2, P0[1, 1] + Q_M2_S3 * t],
        ]
    )
    np.testing.assert_allclose(kf.P, expected, rtol=1e-9)
    np.testing.assert_allclose(kf.x, np.array([x0[0] + t * x0[1], x0[1]]), atol=1e-12)
    assert kf.P[0, 0] > P0[0, 0] and kf.P[1, 1] > P0[1, 1]


def test_nothing_to_predict_before_the_first_measurement():
    kf = ConstantVelocityKF(Q_M2_S3)
    kf.predict(0.01)
    assert not kf.started
    kf.update(np.array([1.0, 2.0]), 0.01)
    np.testing.assert_array_equal(kf.position, [1.0, 2.0])
    np.testing.assert_array_equal(kf.velocity, [0.0, 0.0])


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"sigma_px": 0.0}, r"EstimatorConfig\.sigma_px must be a finite number > 0 \(px.*got 0\.0"),
        ({"sigma_px": -2.0}, r"sigma_px must be a finite number > 0 .*got -2\.0"),
        ({"sigma_px": float("nan")}, r"sigma_px must be a finite number > 0 .*got nan"),
        ({"sigma_px": float("inf")}, r"sigma_px must be a finite number > 0 .*got inf"),
        ({"sigma_px": True}, r"sigma_px must be a finite number > 0 .*got True"),
        ({"sigma_px": "5"}, r"sigma_px must be a finite number > 0 .*got '5'"),
        ({"accel_psd_m2_s3": 0.0}, r"accel_psd_m2_s3 must be a finite number > 0 \(m²/s³.*got 0\.0"),
        ({"accel_psd_m2_s3": -1e-3}, r"accel_psd_m2_s3 must be a finite number > 0 .*got -0\.001"),
        ({"accel_psd_m2_s3": float("nan")}, r"accel_psd_m2_s3 must be a finite number > 0 .*got nan"),
        ({"max_bridge_s": -0.01}, r"max_bridge_s must be a finite number >= 0 \(s.*got -0\.01"),
        ({"max_bridge_s": float("nan")}, r"max_bridge_s must be a finite number >= 0 .*got nan"),
    ],
)
def test_bad_estimator_settings_name_the_value_and_its_range(kwargs, match):
    with pytest.raises(ValueError, match=match):
        EstimatorConfig(**kwargs)


def test_zero_bridge_is_allowed():
    assert EstimatorConfig(max_bridge_s=0.0).max_bridge_s == 0.0


@pytest.mark.parametrize("dt", [-1e-3, float("nan"), float("inf")])
def test_predict_refuses_a_bad_step(dt):
    kf = ConstantVelocityKF(Q_M2_S3)
    with pytest.raises(ValueError, match=r"dt_s must be a finite number >= 0 \(s\)"):
        kf.predict(dt)


def test_update_refuses_bad_measurements():
    kf = ConstantVelocityKF(Q_M2_S3)
    with pytest.raises(ValueError, match=r"sigma must be a finite number > 0"):
        kf.update(np.zeros(2), 0.0)
    with pytest.raises(ValueError, match=r"z must be a finite \(2,\) position"):
        kf.update(np.array([np.nan, 0.0]), 0.01)
