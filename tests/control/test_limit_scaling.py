"""Joint speed limits met apart for translation and rotation ("separate") or by one factor
("together", the old rule): a huge ωz with a small v on the PA10 at home, the realised camera
twist computed with pinocchio's own Jacobian (built here from the URDF, not the kinematics class)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from evservo.control.arm import (
    LIMIT_SCALINGS,
    ArmControllerConfig,
    camera_twist_to_qdot,
    headroom_fraction,
)
from evservo.control.kinematics import ArmKinematics
from evservo.world import assets

BARE = dict(height_gain_per_s=0.0, axis_gain_per_s=0.0, posture_gain_per_s=0.0)
"""No holds, no posture: the commanded twist is the whole task."""
TWIST = np.array([0.03, -0.02, 0.0, 0.0, 0.0, 40.0])
"""m/s and rad/s: ωz far beyond the wrist's 2π rad/s (assets/urdf/pa10.urdf), a small v."""


@pytest.fixture(scope="module")
def arm():
    kin = ArmKinematics()
    model = pin.buildModelFromUrdf(str(kin.urdf_path))
    data = model.createData()
    J = pin.computeFrameJacobian(model, data, kin.home_q, model.getFrameId(assets.DVS_FRAME), pin.LOCAL)
    return kin, J


def _within(qdot, limits):
    return bool(np.all(np.abs(qdot) <= limits * (1 + 1e-12)))


def test_separate_keeps_the_translation_and_together_shrinks_it(arm):
    """Without damping J⁺ is the exact inverse here (J has full rank at home): "separate" realises the
    commanded v exactly and fits ωz into the joints' headroom; "together" scales v down with ωz."""
    kin, J = arm
    limits = np.asarray(kin.velocity_limits)
    out = {}
    for mode in LIMIT_SCALINGS:
        cfg = ArmControllerConfig(damping=0.0, limit_scaling=mode, **BARE)
        qdot = camera_twist_to_qdot(kin, kin.home_q, TWIST, cfg)
        assert _within(qdot, limits)
        assert np.max(np.abs(qdot) / limits) == pytest.approx(1.0)  # saturated: some joint at its limit
        out[mode] = J @ qdot
    np.testing.assert_allclose(out["separate"][:5], TWIST[:5], atol=1e-9)
    assert 0 < out["separate"][5] < TWIST[5]
    factor = out["together"][5] / TWIST[5]  # one factor for the whole command
    np.testing.assert_allclose(out["together"], factor * TWIST, atol=1e-9)
    assert np.linalg.norm(out["together"][:2]) < np.linalg.norm(TWIST[:2]) * factor * (1 + 1e-9)
    assert out["separate"][5] >= out["together"][5]  # the rotation gets at least as much


def test_with_damping_the_translation_error_is_the_damped_least_squares_one(arm):
    """With the default damping μ the realised twist is J J⁺ ξ (J J⁺ = U diag(σ²/(σ² + μ²)) Uᵀ), ξ the
    twist sent through J⁺: v plus the fraction b of ωz that fits. So the translation realised is the
    translation of U diag(σ²/(σ² + μ²)) Uᵀ (v + b ωz) with b read off the realised ωz, to 1e-9."""
    kin, J = arm
    cfg = ArmControllerConfig(limit_scaling="separate", **BARE)
    qdot = camera_twist_to_qdot(kin, kin.home_q, TWIST, cfg)
    assert _within(qdot, np.asarray(kin.velocity_limits))
    U, S, _ = np.linalg.svd(J, full_matrices=False)
    P = U @ np.diag(S**2 / (S**2 + cfg.damping**2)) @ U.T
    rot = np.zeros(6)
    rot[5] = TWIST[5]
    v = TWIST - rot
    realised = J @ qdot
    b = (realised[5] - (P @ v)[5]) / (P @ rot)[5]
    assert 0 < b < 1
    np.testing.assert_allclose(realised, P @ (v + b * rot), atol=1e-9)


def test_without_rotation_both_rules_give_the_same_command_bit_for_bit(arm):
    kin, _ = arm
    twist = np.array([0.5, -0.4, 0.0, 0.0, 0.0, 0.0])  # fast enough to saturate a joint
    a, b = (
        camera_twist_to_qdot(kin, kin.home_q, twist, ArmControllerConfig(limit_scaling=m), table_z=0.0)
        for m in LIMIT_SCALINGS
    )
    np.testing.assert_array_equal(a, b)


def test_headroom_fraction_is_the_largest_factor_that_fits():
    limits = np.array([1.0, 2.0, 3.0])
    base = np.array([0.5, -1.5, 0.0])
    extra = np.array([1.0, -1.0, 0.5])
    b = headroom_fraction(base, extra, limits)
    assert b == pytest.approx(0.5)  # joint 0: 0.5 + b = 1 and joint 1: −1.5 − b = −2
    assert np.all(np.abs(base + b * extra) <= limits + 1e-12)
    assert headroom_fraction(base, 0.01 * extra, limits) == 1.0
    assert headroom_fraction(np.array([1.0, 0.0, 0.0]), extra, limits) == 0.0  # a joint already at its limit
    assert headroom_fraction(base, np.zeros(3), limits) == 1.0


def test_an_unknown_scaling_is_refused_naming_the_choices():
    with pytest.raises(ValueError, match=r"limit_scaling must be one of \('separate', 'together'\).*got 'both'"):
        ArmControllerConfig(limit_scaling="both")
