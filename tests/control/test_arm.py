"""Twist → joint velocities: the damped least squares against the SVD formula, the null-space
posture task, the height/axis hold against its analytic decay, the uniform speed scaling;
and, with the PA10 kinematics, the closed motion of the real arm."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from evservo.control.arm import (
    ArmControllerConfig,
    camera_twist_to_qdot,
    dls_pseudoinverse,
    hold_correction_twist,
    scale_to_joint_limits,
)

DOWN = np.diag([1.0, -1.0, -1.0])  # camera z down, x along world x


def pose(R=DOWN, p=(0.3, 0.1, 0.8)) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = p
    return T


class FakeKinematics:
    """A hand-made constant Jacobian and camera pose with the ArmKinematics interface."""

    def __init__(self, J, T=None, limits=None, home_q=None):
        self.J = np.asarray(J, float)
        self.T = pose() if T is None else T
        self.velocity_limits = np.full(7, 2.0) if limits is None else np.asarray(limits, float)
        self.home_q = np.zeros(7) if home_q is None else np.asarray(home_q, float)

    def camera_pose(self, q, frame="dvs_optical"):
        return self.T

    def camera_jacobian(self, q, frame="dvs_optical"):
        return self.J


def well_conditioned_jacobian(seed=0, sigmas=(1.2, 1.0, 0.9, 0.8, 0.7, 0.6)):
    rng = np.random.default_rng(seed)
    U, _ = np.linalg.qr(rng.normal(size=(6, 6)))
    V, _ = np.linalg.qr(rng.normal(size=(7, 7)))
    return U @ np.diag(sigmas) @ V[:, :6].T, np.array(sigmas)


NO_HOLD = ArmControllerConfig(height_gain_per_s=0.0, axis_gain_per_s=0.0)


def test_dls_matches_svd_formula_and_pinv_without_damping():
    J, sig = well_conditioned_jacobian(1)
    np.testing.assert_allclose(dls_pseudoinverse(J, 0.0), np.linalg.pinv(J), atol=1e-12)
    U, S, Vt = np.linalg.svd(J, full_matrices=False)
    mu = 0.3
    np.testing.assert_allclose(dls_pseudoinverse(J, mu), Vt.T @ np.diag(S / (S**2 + mu**2)) @ U.T, atol=1e-12)


def test_task_is_realised_and_the_posture_term_stays_in_the_null_space():
    J, sig = well_conditioned_jacobian(2)
    rng = np.random.default_rng(2)
    twist, q = rng.normal(size=6) * 0.1, rng.normal(size=7) * 0.5
    mu = 0.02
    base = ArmControllerConfig(damping=mu, posture_gain_per_s=0.0, height_gain_per_s=0.0, axis_gain_per_s=0.0)
    with_posture = ArmControllerConfig(damping=mu, posture_gain_per_s=1.0, height_gain_per_s=0.0, axis_gain_per_s=0.0)
    kin = FakeKinematics(J, limits=np.full(7, 1e3))
    qd0 = camera_twist_to_qdot(kin, q, twist, base)
    qd1 = camera_twist_to_qdot(kin, q, twist, with_posture)
    # DLS task error ≤ μ²/(σ_min² + μ²) ‖ξ‖
    assert np.linalg.norm(J @ qd0 - twist) <= mu**2 / (sig.min() ** 2 + mu**2) * np.linalg.norm(twist) + 1e-15
    assert np.linalg.norm(J @ qd0 - twist) < 1e-3 * np.linalg.norm(twist)
    # the posture term moves the joints but leaks at most max μ²σ/(σ²+μ²) of its size into J q̇
    posture = qd1 - qd0
    assert np.linalg.norm(posture) > 0.1
    leak = np.max(mu**2 * sig / (sig**2 + mu**2))
    assert leak < 1e-3  # μ = 0.02 on σ ≥ 0.6
    assert np.linalg.norm(J @ posture) <= leak * np.linalg.norm(q) + 1e-15


def test_zero_twist_and_zero_correction_leaves_only_the_posture_term():
    J, sig = well_conditioned_jacobian(3)
    q_posture = np.linspace(-0.5, 0.5, 7)
    cfg = ArmControllerConfig(posture_q_rad=tuple(q_posture), desired_height_m=0.5)
    kin = FakeKinematics(J, T=pose(p=(0.3, 0.1, 0.7)))  # axis vertical, 0.5 m above a table at z = 0.2
    assert np.abs(hold_correction_twist(kin.T, 0.2, 0.5, 2.0, 2.0)).max() < 1e-15  # 0.7 − 0.2 − 0.5 rounds
    np.testing.assert_allclose(camera_twist_to_qdot(kin, q_posture, np.zeros(6), cfg, table_z=0.2), 0.0, atol=1e-15)
    away = camera_twist_to_qdot(kin, q_posture + 0.1, np.zeros(6), cfg, table_z=0.2)
    assert np.linalg.norm(away) > 0.01
    leak = np.max(cfg.damping**2 * sig / (sig**2 + cfg.damping**2))
    assert np.linalg.norm(J @ away) <= leak * cfg.posture_gain_per_s * np.linalg.norm(np.full(7, 0.1)) + 1e-15


def test_speed_limits_scale_uniformly_and_keep_the_direction():
    """The "together" rule (the whole q̇ by one factor); "separate" is tests/control/test_limit_scaling.py."""
    J, _ = well_conditioned_jacobian(4)
    limits = np.array([1.0, 1.0, 2.0, 2.0, 3.0, 3.0, 3.0])
    kin = FakeKinematics(J, limits=limits)
    twist = np.array([3.0, -2.0, 1.0, 2.0, 0.5, -4.0])
    together = dict(height_gain_per_s=0.0, axis_gain_per_s=0.0, limit_scaling="together")
    free = camera_twist_to_qdot(
        FakeKinematics(J, limits=np.full(7, 1e6)), np.zeros(7), twist, ArmControllerConfig(**together)
    )
    for scale in (1.0, 0.5):
        cfg = ArmControllerConfig(speed_limit_scale=scale, **together)
        limited = camera_twist_to_qdot(kin, np.zeros(7), twist, cfg)
        assert np.max(np.abs(limited) / (scale * limits)) == pytest.approx(1.0)
        np.testing.assert_allclose(limited / np.linalg.norm(limited), free / np.linalg.norm(free), atol=1e-12)
    small = np.array([0.1, -0.2, 0.0, 0.3, 0.0, 0.0, 0.1])
    np.testing.assert_array_equal(scale_to_joint_limits(small, limits), small)


def test_axis_hold_decays_the_tilt_as_the_analytic_solution():
    # α̇ = −k sin α  ⇒  tan(α/2) = tan(α0/2) e^{−kt}; integrate the body twist with SE(3) exp
    k, dt, alpha0 = 2.0, 1e-3, 0.4
    tilt_axis = np.array([0.6, 0.8, 0.0])
    T = pose(R=pin.exp3(alpha0 * tilt_axis) @ DOWN)
    for step in range(1, 1001):
        twist = hold_correction_twist(T, None, None, 0.0, k)
        assert abs(twist[5]) < 1e-12 and np.all(twist[:3] == 0)  # only ωx, ωy
        T = T @ pin.exp6(pin.Motion(twist * dt)).homogeneous
        if step % 250 == 0:
            alpha = np.arccos(np.clip(-T[2, 2], -1, 1))
            expected = 2 * np.arctan(np.tan(alpha0 / 2) * np.exp(-k * step * dt))
            # stepped forward, the relative error grows like k²·dt·t/2 (first order in dt)
            assert alpha == pytest.approx(expected, rel=k**2 * dt * step * dt)


def test_height_hold_decays_exponentially_also_when_tilted():
    k, dt, table_z, h_d = 3.0, 1e-3, 0.1, 0.5
    T = pose(R=pin.exp3(np.array([0.2, 0.0, 0.0])) @ DOWN, p=(0.0, 0.0, table_z + 0.65))
    for _ in range(1, 501):
        twist = hold_correction_twist(T, table_z, h_d, k, 0.0)
        T = T @ pin.exp6(pin.Motion(twist * dt)).homogeneous
    # ḣ = −k (h − h_d) exactly, stepped forward: (1 − k dt)^n
    assert T[2, 3] - table_z - h_d == pytest.approx(0.15 * (1 - k * dt) ** 500, rel=1e-9)
    np.testing.assert_allclose(T[:2, 3], 0.0, atol=1e-12)  # moved only vertically


def test_bad_inputs_raise():
    J, _ = well_conditioned_jacobian(5)
    kin = FakeKinematics(J)
    with pytest.raises(ValueError, match="speed_limit_scale"):
        ArmControllerConfig(speed_limit_scale=0.0)
    with pytest.raises(ValueError, match="posture_q_rad"):
        ArmControllerConfig(posture_q_rad=(0.0,) * 6)
    with pytest.raises(ValueError, match="table_z"):
        camera_twist_to_qdot(kin, np.zeros(7), np.zeros(6), ArmControllerConfig(desired_height_m=0.5))
    with pytest.raises(ValueError, match="twist_camera"):
        camera_twist_to_qdot(kin, np.zeros(7), np.zeros(5), ArmControllerConfig())
    with pytest.raises(ValueError, match="q must"):
        camera_twist_to_qdot(kin, np.zeros(6), np.zeros(6), ArmControllerConfig())


# --- with the PA10 kinematics (pinocchio on assets/urdf/pa10.urdf) ---------------------------

from evservo.control.kinematics import ArmKinematics  # noqa: E402
from evservo.world.assets import HOME_CAMERA_HEIGHT_M, TABLE_TOP_Z_M  # noqa: E402


def measured_twist(T0, T1, dt):
    """Camera-frame twist that moves T0 to T1 in dt (SE(3) log), independent of the Jacobian."""
    return pin.log6(np.linalg.inv(T0) @ T1).vector / dt


def tilt_deg(T):
    return np.degrees(np.arccos(np.clip(-T[2, 2], -1.0, 1.0)))


def test_pa10_realises_the_commanded_planar_twist():
    kin = ArmKinematics()
    cfg = ArmControllerConfig(desired_height_m=HOME_CAMERA_HEIGHT_M)
    q, dt = kin.home_q, 1e-3
    twist = np.array([0.05, -0.03, 0.0, 0.0, 0.0, 0.2])
    sig_min = np.linalg.svd(kin.camera_jacobian(q), compute_uv=False).min()
    dls_error = cfg.damping**2 / (sig_min**2 + cfg.damping**2)  # relative, DLS task error bound
    T0 = kin.camera_pose(q)
    for _ in range(1000):
        T = kin.camera_pose(q)
        q = q + dt * camera_twist_to_qdot(kin, q, twist, cfg, table_z=TABLE_TOP_Z_M)
        # the realised twist matches the command within the DLS bound (σ_min changes little here)
        # plus the first-order integration error
        assert (
            np.linalg.norm(measured_twist(T, kin.camera_pose(q), dt) - twist)
            < 2 * dls_error * np.linalg.norm(twist) + 1e-4
        )
    T1 = kin.camera_pose(q)
    assert abs(T1[2, 3] - TABLE_TOP_Z_M - HOME_CAMERA_HEIGHT_M) < 1e-3
    assert tilt_deg(T1) < 0.1
    # after 1 s the camera turned 0.2 rad about its axis, which looks down: −0.2 rad of world yaw,
    # and moved along its (turning) x/y axes
    yaw = np.arctan2(T1[1, 0], T1[0, 0]) - np.arctan2(T0[1, 0], T0[0, 0])
    assert yaw == pytest.approx(-0.2, rel=0.02)
    # distance: the chord of a 0.2 rad arc (−0.17 %) and the DLS shortfall (≤ 0.9 %)
    assert np.linalg.norm(T1[:2, 3] - T0[:2, 3]) == pytest.approx(np.hypot(0.05, 0.03), rel=0.01)


def test_pa10_hold_brings_a_tilted_low_camera_back():
    kin = ArmKinematics()
    k = 2.0
    cfg = ArmControllerConfig(desired_height_m=HOME_CAMERA_HEIGHT_M, height_gain_per_s=k, axis_gain_per_s=k)
    q = kin.home_q + np.array([0.05, 0.12, 0.1, 0.1, -0.1, 0.12, 0.0])
    T = kin.camera_pose(q)
    tilt0, dh0 = tilt_deg(T), T[2, 3] - TABLE_TOP_Z_M - HOME_CAMERA_HEIGHT_M
    assert tilt0 > 3.0 and abs(dh0) > 0.02
    dt, steps = 2e-3, 1500  # 3 s = 6 time constants
    for _ in range(steps):
        q = q + dt * camera_twist_to_qdot(kin, q, np.zeros(6), cfg, table_z=TABLE_TOP_Z_M)
    T = kin.camera_pose(q)
    decay = np.exp(-k * dt * steps)
    # both decay at rate k: e^-6 ≈ 0.25 % left; the tilt obeys α̇ = −k sin α (sin α/α ≥ 0.98
    # at 20°, ≤ 13 % more left after 6 time constants) and the DLS error slows both a little
    assert tilt_deg(T) < 1.2 * decay * tilt0
    assert abs(T[2, 3] - TABLE_TOP_Z_M - HOME_CAMERA_HEIGHT_M) < 1.2 * decay * abs(dh0)
    assert np.all(np.abs(camera_twist_to_qdot(kin, q, np.zeros(6), cfg, table_z=TABLE_TOP_Z_M)) <= kin.velocity_limits)
