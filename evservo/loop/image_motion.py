"""How far the image moves between two states of the scene: the largest displacement (px) of the
mobile robots' bounding-box corners and of the table under the image's corners.

It decides how finely the DVS samples a packet and how many sub-renders blur an exposure. World
frame, metres; camera poses ``T_world_camera`` with OpenCV axes; robot poses ``(x_m, y_m, yaw_rad)``.
"""

from __future__ import annotations

import math

import numpy as np
import pybullet as p
from numba import njit

from ..world import assets


def robot_probe_points(world, i: int) -> np.ndarray:
    """(8, 3) corners of mobile robot ``i``'s visual bounding box in its base link frame (m)."""
    base_pos, base_orn = world.robot_link_pose(i)
    body = world.robot_ids[i]
    lo, hi = (np.array(v) for v in p.getAABB(body, -1, physicsClientId=world.client))
    for link in range(p.getNumJoints(body, physicsClientId=world.client)):
        a, b = p.getAABB(body, link, physicsClientId=world.client)
        lo, hi = np.minimum(lo, a), np.maximum(hi, b)
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    R = np.array(p.getMatrixFromQuaternion(list(base_orn))).reshape(3, 3)
    return (corners - np.asarray(base_pos)) @ R  # R^T (c − base), row-wise


@njit(cache=True, nogil=True)
def _project(K, T, X, Y, Z):  # pragma: no cover (jitted)
    """Pixel (u, v) and depth of a world point under camera pose T (OpenCV axes)."""
    dx, dy, dz = X - T[0, 3], Y - T[1, 3], Z - T[2, 3]
    cx = T[0, 0] * dx + T[1, 0] * dy + T[2, 0] * dz
    cy = T[0, 1] * dx + T[1, 1] * dy + T[2, 1] * dz
    cz = T[0, 2] * dx + T[1, 2] * dy + T[2, 2] * dz
    if cz <= 0.0:
        return 0.0, 0.0, cz
    return K[0, 0] * cx / cz + K[0, 2], K[1, 1] * cy / cz + K[1, 2], cz


@njit(cache=True, nogil=True)
def _max_displacement(K, T_a, T_b, local, poses_a, poses_b, width, height, table_z):  # pragma: no cover
    best = 0.0
    n_robots, n_pts = local.shape[0], local.shape[1]
    for r in range(n_robots):
        ca, sa = math.cos(poses_a[r, 2]), math.sin(poses_a[r, 2])
        cb, sb = math.cos(poses_b[r, 2]), math.sin(poses_b[r, 2])
        for k in range(n_pts):
            x, y, z = local[r, k, 0], local[r, k, 1], local[r, k, 2]
            ua, va, za = _project(K, T_a, poses_a[r, 0] + ca * x - sa * y, poses_a[r, 1] + sa * x + ca * y, table_z + z)
            ub, vb, zb = _project(K, T_b, poses_b[r, 0] + cb * x - sb * y, poses_b[r, 1] + sb * x + cb * y, table_z + z)
            if za > 0.0 and zb > 0.0:
                best = max(best, math.hypot(ub - ua, vb - va))
    for cu in (0.0, width - 1.0, (width - 1.0) / 2.0):  # the table under the image's corners and centre
        for cv in (0.0, height - 1.0, (height - 1.0) / 2.0):
            rx, ry = (cu - K[0, 2]) / K[0, 0], (cv - K[1, 2]) / K[1, 1]
            dx = T_a[0, 0] * rx + T_a[0, 1] * ry + T_a[0, 2]
            dy = T_a[1, 0] * rx + T_a[1, 1] * ry + T_a[1, 2]
            dz = T_a[2, 0] * rx + T_a[2, 1] * ry + T_a[2, 2]
            if dz >= -1e-9:
                continue  # this ray never meets the table
            s = (table_z - T_a[2, 3]) / dz
            ub, vb, zb = _project(K, T_b, T_a[0, 3] + s * dx, T_a[1, 3] + s * dy, table_z)
            if zb > 0.0:
                best = max(best, math.hypot(ub - cu, vb - cv))
    return best


class MotionProbe:
    """Image motion between two scene states for one camera: ``K`` (3×3), ``size`` (W, H) and each
    robot's probe points in its own frame (:func:`robot_probe_points`)."""

    def __init__(self, K: np.ndarray, size: tuple[int, int], robot_points: list[np.ndarray]) -> None:
        self.K, self.size = np.ascontiguousarray(K, dtype=float), size
        pts = (
            np.array(robot_points, dtype=float).reshape(len(robot_points), -1, 3)
            if robot_points
            else np.zeros((0, 1, 3))
        )
        self.robot_points = np.ascontiguousarray(pts)

    def displacement_px(self, T_a: np.ndarray, poses_a, T_b: np.ndarray, poses_b) -> float:
        """The largest image displacement (px) of any probe point between state a and state b;
        points behind either camera pose are left out."""
        pa = np.asarray(poses_a, dtype=float).reshape(-1, 3)
        pb = np.asarray(poses_b, dtype=float).reshape(-1, 3)
        return float(
            _max_displacement(
                self.K,
                np.ascontiguousarray(T_a),
                np.ascontiguousarray(T_b),
                self.robot_points,
                pa,
                pb,
                float(self.size[0]),
                float(self.size[1]),
                assets.TABLE_TOP_Z_M,
            )
        )
