"""ArmKinematics (pinocchio) against pybullet, an independent implementation of the same URDF."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pybullet as p
import pytest

from evservo.control.kinematics import ArmKinematics
from evservo.world import assets

FRAMES = (assets.FLANGE_FRAME, assets.DVS_FRAME, assets.RGB_FRAME)


@pytest.fixture(scope="module")
def kin() -> ArmKinematics:
    return ArmKinematics()


@pytest.fixture(scope="module")
def bullet():
    """A bare pybullet client with the PA10 (no World), and its link indices by name."""
    client = p.connect(p.DIRECT)
    arm = p.loadURDF(
        str(assets.pa10_urdf()), useFixedBase=True, flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=client
    )
    links = {
        p.getJointInfo(arm, j, physicsClientId=client)[12].decode(): j
        for j in range(p.getNumJoints(arm, physicsClientId=client))
    }
    yield client, arm, links
    p.disconnect(client)


def _bullet_pose(bullet, q: np.ndarray, frame: str) -> np.ndarray:
    client, arm, links = bullet
    for j, v in enumerate(q):
        p.resetJointState(arm, j, float(v), physicsClientId=client)
    state = p.getLinkState(arm, links[frame], computeForwardKinematics=True, physicsClientId=client)
    T = np.eye(4)
    T[:3, :3] = np.array(p.getMatrixFromQuaternion(state[5])).reshape(3, 3)
    T[:3, 3] = state[4]
    return T


def _random_qs(kin: ArmKinematics, n: int, seed: int) -> np.ndarray:
    lower, upper = kin.joint_limits
    return np.random.default_rng(seed).uniform(lower, upper, size=(n, 7))


def _rotation_error_rad(Ra: np.ndarray, Rb: np.ndarray) -> float:
    return float(np.linalg.norm(pin.log3(Ra.T @ Rb)))


def test_forward_kinematics_matches_pybullet(kin, bullet):
    for q in _random_qs(kin, 25, seed=1):
        for frame in FRAMES:
            ours, theirs = kin.camera_pose(q, frame), _bullet_pose(bullet, q, frame)
            assert np.linalg.norm(ours[:3, 3] - theirs[:3, 3]) < 1e-6, frame
            assert _rotation_error_rad(ours[:3, :3], theirs[:3, :3]) < 1e-6, frame


def test_camera_jacobian_matches_finite_differences_of_pybullet_fk(kin, bullet):
    # pybullet's link states carry up to ~1.3e-7 of rounding (its quaternions' norms are off by ~2e-8),
    # so a central difference with step h has noise ~1.3e-7/h and truncation ~h^2/6 * |d3f/dq3|
    # (|d3f/dq3| <~ 1.3 m, the arm's reach): h = 1e-2 gives <~ 1e-5 + 2e-5, under the 1e-4 tolerance.
    # The 1e-6 comparison is the calculateJacobian test below.
    h = 1e-2
    for q in _random_qs(kin, 5, seed=2):
        for frame in (assets.DVS_FRAME, assets.RGB_FRAME):
            T = _bullet_pose(bullet, q, frame)
            R = T[:3, :3]
            fd = np.zeros((6, 7))
            for i in range(7):
                dq = np.zeros(7)
                dq[i] = h
                Tp, Tm = _bullet_pose(bullet, q + dq, frame), _bullet_pose(bullet, q - dq, frame)
                fd[:3, i] = R.T @ (Tp[:3, 3] - Tm[:3, 3]) / (2 * h)  # linear velocity, camera frame
                fd[3:, i] = (pin.log3(R.T @ Tp[:3, :3]) - pin.log3(R.T @ Tm[:3, :3])) / (2 * h)  # ω, camera frame
            assert np.allclose(kin.camera_jacobian(q, frame), fd, atol=1e-4), frame


def test_camera_jacobian_matches_pybullet_calculate_jacobian(kin, bullet):
    client, arm, links = bullet
    for q in _random_qs(kin, 5, seed=4):
        for j, v in enumerate(q):
            p.resetJointState(arm, j, float(v), physicsClientId=client)
        for frame in (assets.DVS_FRAME, assets.RGB_FRAME):
            state = p.getLinkState(arm, links[frame], computeForwardKinematics=True, physicsClientId=client)
            # localPosition is taken in the URDF link frame here (pybullet 3.2.x; its docs say "around the
            # centre of mass", but [0, 0, 0] is the link origin: the camera links' COMs are 4 cm away from it)
            lin, ang = p.calculateJacobian(
                arm, links[frame], [0.0, 0.0, 0.0], q.tolist(), [0.0] * 7, [0.0] * 7, physicsClientId=client
            )
            R = np.array(p.getMatrixFromQuaternion(state[5])).reshape(3, 3)
            world = np.vstack([np.array(lin), np.array(ang)])
            local = np.vstack([R.T @ world[:3], R.T @ world[3:]])
            assert np.allclose(kin.camera_jacobian(q, frame), local, atol=1e-6), frame


def test_limits_and_home_pose(kin):
    lower, upper = kin.joint_limits
    assert np.allclose(upper, np.radians([177, 91, 174, 137, 255, 165, 360])) and np.allclose(lower, -upper)
    assert np.allclose(kin.velocity_limits, [1, 1, 2, 2, 2 * np.pi, 2 * np.pi, 2 * np.pi])
    home = kin.home_q
    assert np.all(home > lower + 0.2) and np.all(home < upper - 0.2)  # well inside the limits
    for frame in (assets.DVS_FRAME, assets.RGB_FRAME):
        T = kin.camera_pose(home, frame)
        angle = np.degrees(np.arccos(np.clip(T[:3, 2] @ [0, 0, -1], -1, 1)))
        assert angle < 1.0, frame
        assert T[2, 3] - assets.TABLE_TOP_Z_M == pytest.approx(assets.HOME_CAMERA_HEIGHT_M, abs=0.01)
    # non-singular: the smallest singular value of the 6×7 camera Jacobian stays well away from 0
    assert np.linalg.svd(kin.camera_jacobian(home), compute_uv=False).min() > 0.1


def test_bad_input_is_refused(kin, tmp_path):
    with pytest.raises(ValueError, match="q must be 7"):
        kin.camera_pose(np.zeros(6))
    with pytest.raises(ValueError, match="q must be 7"):
        kin.camera_jacobian(np.full(7, np.nan))
    with pytest.raises(ValueError, match="unknown frame 'camera'"):
        kin.camera_pose(np.zeros(7), "camera")
    with pytest.raises(FileNotFoundError, match="nothing.urdf"):
        ArmKinematics(tmp_path / "nothing.urdf")
