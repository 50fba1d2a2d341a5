"""IBVS: the conversion against OpenCV, the interaction matrix against finite differences of
a rigid camera motion (pinocchio's SE(3) exponential), and the closed law on a simulated
camera that moves by the commanded twist."""

from __future__ import annotations

import cv2
import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from evservo.control.ibvs import (
    PLANAR_COLUMNS,
    IBVSConfig,
    ibvs_twist,
    interaction_matrix,
    normalised_to_pixels,
    pixels_to_normalised,
    planar_interaction,
    planar_to_twist,
)

K = np.array([[110.0, 0.0, 63.5], [0.0, 112.0, 64.5], [0.0, 0.0, 1.0]])


def project(T_world_camera: np.ndarray, P_world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Normalised coordinates (N, 2) and depths (N,) of world points seen from the camera."""
    T_cw = np.linalg.inv(T_world_camera)
    P = P_world @ T_cw[:3, :3].T + T_cw[:3, 3]
    return P[:, :2] / P[:, 2:3], P[:, 2]


def move(T_world_camera: np.ndarray, twist: np.ndarray, dt: float) -> np.ndarray:
    """The camera pose after moving for dt with the camera-frame twist (body twist)."""
    return T_world_camera @ pin.exp6(pin.Motion(np.asarray(twist) * dt)).homogeneous


def looking_down(x: float, y: float, height: float, yaw: float) -> np.ndarray:
    """Camera above the table plane z = 0 at (x, y, height), optical axis down, rotated by yaw."""
    c, s = np.cos(yaw), np.sin(yaw)
    Rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    T = np.eye(4)
    T[:3, :3] = Rz @ np.diag([1.0, -1.0, -1.0])
    T[:3, 3] = (x, y, height)
    return T


# four points on the table, laid out like an AVF (two on an axis, two on its perpendicular)
TARGET = np.array([[0.04, 0.01, 0.0], [-0.04, 0.01, 0.0], [0.0, 0.05, 0.0], [0.0, -0.03, 0.0]])


def test_pixel_conversion_matches_opencv_and_round_trips():
    rng = np.random.default_rng(0)
    uv = rng.uniform(0, 127, size=(20, 2))
    xy = pixels_to_normalised(uv, K)
    xy_cv = cv2.undistortPoints(uv.reshape(-1, 1, 2), K, None).reshape(-1, 2)
    np.testing.assert_allclose(xy, xy_cv, atol=1e-9)
    np.testing.assert_allclose(normalised_to_pixels(xy, K), uv, atol=1e-9)


def test_bad_inputs_raise():
    with pytest.raises(ValueError, match="K"):
        pixels_to_normalised(np.zeros((1, 2)), np.eye(2))
    with pytest.raises(ValueError, match="Z"):
        interaction_matrix(np.zeros((2, 2)), -1.0)
    with pytest.raises(ValueError, match="Z"):
        interaction_matrix(np.zeros((2, 2)), np.ones(3))
    with pytest.raises(ValueError, match="lambda_per_s"):
        IBVSConfig(lambda_per_s=0.0)
    with pytest.raises(ValueError, match="interaction"):
        IBVSConfig(interaction="middle")
    with pytest.raises(ValueError, match="s_d"):
        ibvs_twist(np.zeros(8), np.zeros(6), 0.5, IBVSConfig())


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
)
def test_interaction_matrix_matches_finite_difference_of_rigid_motion(seed):
    rng = np.random.default_rng(seed)
    P_cam = np.column_stack((rng.uniform(-0.4, 0.4, (5, 2)), rng.uniform(0.3, 2.0, 5)))
    twist = rng.uniform(-1, 1, 6)
    T0 = np.eye(4)  # world = camera at t = 0, so P_cam are the world points too
    xy0, Z0 = project(T0, P_cam)
    h = 1e-6
    xy_p, _ = project(move(T0, twist, h), P_cam)
    xy_m, _ = project(move(T0, twist, -h), P_cam)
    s_dot_fd = ((xy_p - xy_m) / (2 * h)).ravel()
    s_dot = interaction_matrix(xy0, Z0) @ twist
    np.testing.assert_allclose(s_dot, s_dot_fd, rtol=1e-6, atol=1e-7)


def test_planar_restriction_keeps_vx_vy_wz_and_expands_with_zeros():
    xy = np.array([[0.1, -0.2], [0.3, 0.05]])
    L = interaction_matrix(xy, 0.5)
    Lp = planar_interaction(L)
    assert Lp.shape == (4, 3)
    np.testing.assert_array_equal(Lp, L[:, [0, 1, 5]])
    assert PLANAR_COLUMNS == (0, 1, 5)
    np.testing.assert_array_equal(planar_to_twist([1.0, 2.0, 3.0]), [1.0, 2.0, 0.0, 0.0, 0.0, 3.0])


def test_planar_twist_is_least_squares_solution_in_the_plane():
    rng = np.random.default_rng(3)
    s = rng.uniform(-0.3, 0.3, 8)
    s_d = s + rng.uniform(-0.05, 0.05, 8)
    cfg = IBVSConfig(lambda_per_s=2.0, max_linear_speed_m_s=1e3, max_angular_speed_rad_s=1e3)
    twist = ibvs_twist(s, s_d, 0.5, cfg)
    assert twist[2] == twist[3] == twist[4] == 0.0
    Lp = planar_interaction(interaction_matrix(s.reshape(-1, 2), 0.5))
    v = twist[[0, 1, 5]]
    # normal equations of min ||Lp v + λ e||
    np.testing.assert_allclose(Lp.T @ (Lp @ v + cfg.lambda_per_s * (s - s_d)), 0.0, atol=1e-10)


def test_no_features_gives_zero_twist():
    np.testing.assert_array_equal(ibvs_twist(None, np.zeros(8), 0.5, IBVSConfig()), np.zeros(6))


def test_speed_limits_scale_the_whole_twist():
    s = np.array([0.3, 0.0, -0.3, 0.0, 0.0, 0.3, 0.0, -0.3])
    s_d = s + 0.2
    fast = ibvs_twist(s, s_d, 0.5, IBVSConfig(lambda_per_s=50.0, max_linear_speed_m_s=1e3, max_angular_speed_rad_s=1e3))
    cfg = IBVSConfig(lambda_per_s=50.0, max_linear_speed_m_s=0.1, max_angular_speed_rad_s=1e3)
    slow = ibvs_twist(s, s_d, 0.5, cfg)
    assert np.linalg.norm(slow[:3]) == pytest.approx(0.1)
    np.testing.assert_allclose(slow / np.linalg.norm(slow), fast / np.linalg.norm(fast), atol=1e-12)


def run_servo(cfg, T_start, T_goal, dt, steps, target=TARGET, target_velocity=None, feed_forward=False):
    """Closed loop: features from the projection, twist from ibvs_twist, camera moved by it."""
    s_d = project(T_goal, target)[0].ravel()
    T = T_start.copy()
    errors = []
    for k in range(steps):
        P = target + (0 if target_velocity is None else target_velocity * k * dt)
        xy, Z = project(T, P)
        s = xy.ravel()
        errors.append(normalised_to_pixels(xy, K) - normalised_to_pixels(s_d.reshape(-1, 2), K))
        s_dot_target = None
        if feed_forward:  # image velocity caused by the target's own motion, camera still
            xy_next, _ = project(T, P + target_velocity * 1e-6)
            s_dot_target = ((xy_next - xy) / 1e-6).ravel()
        T = move(T, ibvs_twist(s, s_d, Z, cfg, s_dot_target=s_dot_target), dt)
    return np.array(errors)


@pytest.mark.parametrize("interaction", ["current", "desired", "mean"])
def test_planar_ibvs_converges_exponentially_on_a_static_target(interaction):
    lam, dt = 2.0, 0.005
    cfg = IBVSConfig(lambda_per_s=lam, interaction=interaction, max_linear_speed_m_s=10, max_angular_speed_rad_s=10)
    errors = run_servo(cfg, looking_down(0.05, -0.03, 0.5, 0.3), looking_down(0.0, 0.0, 0.5, 0.0), dt, 700)
    norms = np.linalg.norm(errors.reshape(len(errors), -1), axis=1)
    assert norms[0] > 20.0  # a real initial error, in px
    assert np.abs(errors[-1]).max() < 0.5
    ratios = norms[1:] / norms[:-1]
    if interaction == "current":
        # exact L at the current features: the per-step ratio is 1 − λ·dt up to the small
        # non-linearity of the 0.3 rad rotation, and exactly so once the error is small
        assert np.all(np.abs(ratios - (1 - lam * dt)) < 5e-5)
        assert np.abs(ratios[-100:] - (1 - lam * dt)).max() < 1e-8
    else:
        assert np.all(ratios < 1.0)
        assert np.abs(ratios[-100:] - (1 - lam * dt)).max() < 1e-6


def test_full_6dof_ibvs_converges_from_a_tilted_pose():
    lam, dt = 2.0, 0.005
    cfg = IBVSConfig(lambda_per_s=lam, dofs="full", max_linear_speed_m_s=10, max_angular_speed_rad_s=10)
    T_start = looking_down(0.02, 0.01, 0.55, 0.2) @ pin.exp6(pin.Motion(np.r_[0, 0, 0, 0.1, -0.08, 0])).homogeneous
    errors = run_servo(cfg, T_start, looking_down(0.0, 0.0, 0.5, 0.0), dt, 900)
    norms = np.linalg.norm(errors.reshape(len(errors), -1), axis=1)
    assert np.abs(errors[-1]).max() < 0.5
    assert np.abs(norms[-100:] / norms[-101:-1] - (1 - lam * dt)).max() < 1e-7


def test_feed_forward_removes_the_lag_on_a_moving_target():
    lam, dt, steps = 2.0, 0.005, 900
    velocity = np.array([0.05, -0.02, 0.0])  # m/s on the table
    cfg = IBVSConfig(lambda_per_s=lam, max_linear_speed_m_s=10, max_angular_speed_rad_s=10)
    T0 = looking_down(0.0, 0.0, 0.5, 0.0)
    lagging = run_servo(cfg, T0, T0, dt, steps, target_velocity=velocity)
    tracked = run_servo(cfg, T0, T0, dt, steps, target_velocity=velocity, feed_forward=True)
    # without feed-forward the steady lag is |ṡ_target| / λ: velocity/Z·f/λ px per point
    expected_lag_px = np.hypot(velocity[0] * K[0, 0], velocity[1] * K[1, 1]) / 0.5 / lam
    lag = np.linalg.norm(lagging[-1], axis=1)
    np.testing.assert_allclose(lag, expected_lag_px, rtol=1e-3)
    # a pure translation is matched exactly by the planar law with the true ṡ_target
    assert np.abs(tracked).max() < 1e-3
