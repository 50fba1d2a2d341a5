"""The axis confidence against analytic second moments: a disc and a square have none, a line is
certain, a uniform L × W rectangle gives 1 − (W/L)², whatever its rotation; bad thresholds refused."""

from __future__ import annotations

import math

import numpy as np
import pytest

from evservo.axis import AXIS_CONFIDENCE_MIN, axis_confidence, check_axis_confidence_min, elongation


def rectangle_moments(length, width, angle_rad):
    """Second moments (px²) of a uniform length × width rectangle turned by ``angle_rad``: L²/12, W²/12."""
    R = np.array([[math.cos(angle_rad), -math.sin(angle_rad)], [math.sin(angle_rad), math.cos(angle_rad)]])
    return R @ np.diag([length**2 / 12.0, width**2 / 12.0]) @ R.T


@pytest.mark.parametrize("angle", [0.0, 0.4, 1.3, -2.2])
@pytest.mark.parametrize(("length", "width"), [(10.0, 10.0), (18.0, 12.0), (30.0, 3.0), (40.0, 0.0)])
def test_elongation_of_a_rectangle_is_one_minus_the_squared_aspect(length, width, angle):
    A = rectangle_moments(length, width, angle)
    expected = 1.0 - (width / length) ** 2
    assert elongation(A[0, 0], A[0, 1], A[1, 1]) == pytest.approx(expected, abs=1e-12)
    major = np.array([math.cos(angle), math.sin(angle)])
    assert axis_confidence(A, major) == pytest.approx(expected, abs=1e-12)
    assert axis_confidence(A, 3.0 * major) == pytest.approx(expected, abs=1e-12)  # any length of axis


def test_a_disc_has_no_axis_and_a_line_is_certain():
    rng = np.random.default_rng(0)
    r = np.sqrt(rng.uniform(0, 1, 200_000)) * 10.0
    phi = rng.uniform(0, 2 * np.pi, r.size)
    disc = np.cov(np.stack((r * np.cos(phi), r * np.sin(phi))))
    assert elongation(disc[0, 0], disc[0, 1], disc[1, 1]) < 0.02  # sampling error of 2e5 points
    t = rng.uniform(-5, 5, 1000)
    line = np.cov(np.stack((t * 0.6, t * 0.8)))
    assert elongation(line[0, 0], line[0, 1], line[1, 1]) == pytest.approx(1.0, abs=1e-9)


def test_the_confidence_along_the_minor_axis_is_zero_and_degenerate_moments_give_zero():
    A = rectangle_moments(20.0, 5.0, 0.3)
    minor = np.array([-math.sin(0.3), math.cos(0.3)])
    assert axis_confidence(A, minor) == 0.0
    assert elongation(0.0, 0.0, 0.0) == 0.0
    assert elongation(math.nan, 0.0, 1.0) == 0.0
    assert axis_confidence(A, np.zeros(2)) == 0.0
    assert axis_confidence(np.zeros((2, 2)), np.array([1.0, 0.0])) == 0.0


def test_the_first_order_axis_error_is_the_shear_over_the_confidence():
    """The module's derivation: a shear δ (u⊥ᵀ δA u = ε λ_max) turns the major axis by ≈ ε / c."""
    for length, width in ((18.0, 12.0), (30.0, 10.0), (40.0, 4.0)):
        A = rectangle_moments(length, width, 0.0)
        c = elongation(A[0, 0], A[0, 1], A[1, 1])
        eps = 1e-4
        B = A + eps * A[0, 0] * np.array([[0.0, 1.0], [1.0, 0.0]])
        w, v = np.linalg.eigh(B)
        turned = math.atan2(v[1, 1], v[0, 1])
        turned = (turned + math.pi / 2) % math.pi - math.pi / 2
        assert abs(turned) == pytest.approx(eps / c, rel=1e-3)


@pytest.mark.parametrize("bad", [-0.1, 1.5, math.nan, math.inf, "0.5", True, None])
def test_a_threshold_outside_0_1_is_refused_naming_the_value_and_range(bad):
    with pytest.raises(ValueError, match=r"axis_confidence_min must be a number in \[0, 1\].*got"):
        check_axis_confidence_min(bad)


def test_the_default_threshold_is_in_range():
    assert check_axis_confidence_min(AXIS_CONFIDENCE_MIN) == AXIS_CONFIDENCE_MIN
    assert check_axis_confidence_min(0) == 0.0 and check_axis_confidence_min(1) == 1.0
