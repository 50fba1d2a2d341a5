"""One source's target estimate: its geometry against a pinhole projection written here, the camera's
own motion kept out of the target's velocity, the bridge against the true projection, and the
feed-forward against a numerical derivative of the projection."""

from __future__ import annotations

import numpy as np
import pytest

from evservo.control.estimator import EstimatorConfig
from evservo.control.target_estimate import TargetEstimate, pixels_to_plane, plane_to_pixels

K = np.array([[112.5, 0.0, 63.5], [0.0, 112.5, 63.5], [0.0, 0.0, 1.0]])
PLANE_Z_M = 0.78  # the robot's top (m, world)
DT_S = 1e-3


def pose(x, y, z=1.32, yaw=0.3, tilt=0.05) -> np.ndarray:
    """A camera looking down (OpenCV axes), turned by ``yaw`` about world z and tilted by ``tilt`` (rad)."""
    down = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])
    c, s = np.cos(yaw), np.sin(yaw)
    Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    ct, st = np.cos(tilt), np.sin(tilt)
    Rx = np.array([[1.0, 0.0, 0.0], [0.0, ct, -st], [0.0, st, ct]])
    T = np.eye(4)
    T[:3, :3] = Rz @ down @ Rx
    T[:3, 3] = (x, y, z)
    return T


def project(points_w, T):
    """Pinhole projection, written out: u = fx X/Z + cx, v = fy Y/Z + cy of the camera-frame point."""
    out = []
    for p in np.atleast_2d(points_w):
        X, Y, Z = T[:3, :3].T @ (p - T[:3, 3])
        out.append((K[0, 0] * X / Z + K[0, 2], K[1, 1] * Y / Z + K[1, 2]))
    return np.array(out)


SHAPE_M = np.array([[0.03, 0.0], [-0.03, 0.0], [0.0, 0.03], [0.0, -0.03]])  # four points about the centre


def target_points(centre_xy):
    return np.column_stack((SHAPE_M + centre_xy, np.full(4, PLANE_Z_M)))


def test_pixels_cast_onto_the_plane_are_the_points_that_project_there():
    T = pose(0.6, 0.3)
    world = target_points(np.array([0.62, 0.27]))
    px = project(world, T)
    np.testing.assert_allclose(pixels_to_plane(px, K, T, PLANE_Z_M), world, atol=1e-12)
    np.testing.assert_allclose(plane_to_pixels(world, K, T), px, atol=1e-9)


def test_a_camera_looking_up_is_refused():
    T = pose(0.6, 0.3, z=0.5)  # below the plane
    with pytest.raises(ValueError, match="camera must be above the plane"):
        pixels_to_plane(np.array([[63.5, 63.5]]), K, T, PLANE_Z_M)


START_XY_M = np.array([0.6, 0.3])


def run(estimate, camera_v, target_v, steps, start=START_XY_M):
    """Noise-free measurements of a target moving at ``target_v`` under a camera moving at ``camera_v``."""
    for k in range(steps):
        t = k * DT_S
        T = pose(*(start + camera_v * t))
        centre = start + np.array([0.02, -0.01]) + target_v * t
        estimate.observe(t, project(target_points(centre), T), K, T, PLANE_Z_M)
    return steps * DT_S


@pytest.mark.parametrize("target_v", [np.zeros(2), np.array([0.3, -0.1])])
def test_the_velocity_is_the_targets_not_the_cameras(target_v):
    """The camera moves at 0.2 m/s: its own motion moves the image, yet the estimate is the target's."""
    est = TargetEstimate(EstimatorConfig(sigma_px=1.0, accel_psd_m2_s3=0.05))
    run(est, np.array([0.2, 0.1]), target_v, 400)
    np.testing.assert_allclose(est.velocity_m_s, target_v, atol=1e-3)


def test_the_bridge_is_the_true_projection_of_the_moving_target_then_nothing():
    cfg = EstimatorConfig(sigma_px=1.0, accel_psd_m2_s3=0.05, max_bridge_s=0.05)
    est = TargetEstimate(cfg)
    camera_v, target_v, start = np.array([0.1, 0.05]), np.array([0.3, -0.1]), np.array([0.6, 0.3])
    t_end = run(est, camera_v, target_v, 400, start)
    for k in range(50):  # 50 packets without features, the camera still moving
        t = t_end + k * DT_S
        T = pose(*(start + camera_v * t))
        got = est.observe(t, None, K, T, PLANE_Z_M)
        truth = project(target_points(start + np.array([0.02, -0.01]) + target_v * t), T)
        assert est.bridged
        np.testing.assert_allclose(got, truth, atol=0.05)  # px: the velocity is exact to 1e-3 m/s
    T = pose(*(start + camera_v * (t_end + 0.0511)))
    assert est.observe(t_end + 0.0511, None, K, T, PLANE_Z_M) is None  # past the 0.05 s bridge
    assert not est.bridged


def test_a_measurement_after_a_long_gap_starts_afresh():
    est = TargetEstimate(EstimatorConfig(sigma_px=1.0, max_bridge_s=0.01))
    t_end = run(est, np.zeros(2), np.array([0.3, 0.0]), 200)
    T = pose(0.6, 0.3)
    est.observe(t_end + 0.5, project(target_points(np.array([0.7, 0.3])), T), K, T, PLANE_Z_M)
    np.testing.assert_array_equal(est.velocity_m_s, [0.0, 0.0])  # no old velocity carried over the gap


def test_time_going_back_is_refused():
    est = TargetEstimate(EstimatorConfig())
    T = pose(0.6, 0.3)
    est.observe(1.0, None, K, T, PLANE_Z_M)
    with pytest.raises(ValueError, match="time went back"):
        est.observe(0.5, None, K, T, PLANE_Z_M)


def test_feedforward_is_the_image_velocity_of_the_target_with_the_camera_held():
    """ṡ_target against the numerical derivative of the target's normalised image points (a tilted
    camera, so the depth term counts too)."""
    est = TargetEstimate(EstimatorConfig(sigma_px=1.0))
    target_v = np.array([0.3, -0.1])
    run(est, np.zeros(2), target_v, 600)
    T = pose(0.6, 0.3, tilt=0.2)
    centre, h = np.array([0.63, 0.28]), 1e-6
    pts = target_points(centre)
    sn = ((project(pts, T) - K[:2, 2]) / K[0, 0]).ravel()
    moved = ((project(target_points(centre + target_v * h), T) - K[:2, 2]) / K[0, 0]).ravel()
    cam = (pts - T[:3, 3]) @ T[:3, :3]
    got = est.image_velocity(sn, cam[:, 2], T)  # each point's own depth
    np.testing.assert_allclose(got, (moved - sn) / h, rtol=2e-3, atol=1e-5)
