"""One source's estimate of the target: its features' centre, filtered where the target moves.

What is filtered, and why there: the centre of the features (the mean of their four points) is cast
from the camera onto the plane of the robot's top (world frame, z up) and the constant-velocity
filter (:class:`~evservo.control.estimator.ConstantVelocityKF`) runs on that world point (x, y in m,
velocity in m/s). The camera's own motion is then out of the state by construction: the pose each
measurement was taken from (the arm's kinematics) places it in the world, so the filter's velocity is
the target's, not the camera's, with no differencing of poses. Filtering in the image instead would
make the servo's own accelerations process noise (the image moves with the camera), with lag where
the camera speeds up; and the constant-velocity model holds for the robot on the table, not for its
image under a moving camera.

What the servo gets back, both in the camera's current pose:

- :meth:`TargetEstimate.observe`: the features to servo on. Measured ones are used as they are (the
  filter takes them); without a measurement, the last measured points moved on the plane by the motion
  the filter predicts since then and projected into the camera's current pose (``bridged``), for up to
  ``max_bridge_s``; after that, None, and the filter starts afresh at the next measurement.
- :meth:`TargetEstimate.image_velocity`: the feed-forward ``ṡ_target`` (normalised units per s,
  stacked like ``s``), the image velocity the target's estimated world velocity gives each feature
  point with the camera held still: ``ẋ = (Ẋ − x Ż) / Z``, ``ẏ = (Ẏ − y Ż) / Z`` of the velocity
  ``(Ẋ, Ẏ, Ż) = Rᵀ v`` in the camera frame.

The σ of the features is in pixels; at the top's depth ``Z`` one pixel is ``Z / f`` metres (``f`` the
geometric mean of fx and fy), which is the σ the filter is given. Times in s.
"""

from __future__ import annotations

import math

import numpy as np

from .estimator import ConstantVelocityKF, EstimatorConfig
from .ibvs import normalised_to_pixels, pixels_to_normalised


def pixels_to_plane(points_px, K: np.ndarray, T_world_camera: np.ndarray, plane_z_m: float) -> np.ndarray:
    """World points (N, 3) where the rays of the pixels ``points_px`` (N, 2) meet the plane
    ``z = plane_z_m`` (m). ValueError when a ray does not go down to the plane."""
    xy = pixels_to_normalised(points_px, K)
    rays = np.column_stack((xy, np.ones(len(xy)))) @ T_world_camera[:3, :3].T
    origin = T_world_camera[:3, 3]
    if not (rays[:, 2] < 0).all() or not origin[2] > plane_z_m:
        raise ValueError("pixels_to_plane: the camera must be above the plane and look down at it")
    scale = (plane_z_m - origin[2]) / rays[:, 2]
    return origin + rays * scale[:, None]


def plane_to_pixels(points_w, K: np.ndarray, T_world_camera: np.ndarray) -> np.ndarray:
    """Pixels (N, 2) of the world points ``points_w`` (N, 3) in the camera at ``T_world_camera``."""
    cam = (np.asarray(points_w, dtype=float) - T_world_camera[:3, 3]) @ T_world_camera[:3, :3]
    return normalised_to_pixels(cam[:, :2] / cam[:, 2:3], K)


class TargetEstimate:
    """The estimate of one source (module docstring); :meth:`reset` when the source stops being used."""

    def __init__(self, config: EstimatorConfig) -> None:
        self.config = config
        self._kf = ConstantVelocityKF(config.accel_psd_m2_s3)
        self._t: float | None = None  # the filter's time (s)
        self._last: tuple[float, np.ndarray, np.ndarray] | None = None  # (t, points on the plane, centre then)
        self.bridged = False
        """Whether the newest :meth:`observe` gave predicted features."""

    @property
    def velocity_m_s(self) -> np.ndarray | None:
        """The target's estimated world velocity (vx, vy) on its plane (m/s), None before a measurement."""
        return self._kf.velocity if self._kf.started else None

    @property
    def covariance(self) -> np.ndarray | None:
        """The filter's 2×2 covariance per axis (m², m²/s, m²/s²), None before a measurement."""
        return None if self._kf.P is None else self._kf.P.copy()

    def reconfigure(self, config: EstimatorConfig) -> None:
        """New parameters; the state is kept (a slider moved live)."""
        self.config = config
        self._kf.q = config.accel_psd_m2_s3

    def reset(self) -> None:
        self._kf.reset()
        self._t = self._last = None
        self.bridged = False

    def observe(self, t_s: float, points_px, K, T_world_camera, plane_z_m: float) -> np.ndarray | None:
        """The features (4, 2) px to servo on at ``t_s`` in the camera at ``T_world_camera`` (module
        docstring), given the measured ``points_px`` (None: none this time) taken at ``t_s`` from that
        pose; the top's plane is ``z = plane_z_m`` (m, world)."""
        if self._t is not None and t_s < self._t:
            raise ValueError(f"TargetEstimate.observe: time went back from {self._t} s to {t_s} s")
        if self._last is not None and t_s - self._last[0] > self.config.max_bridge_s + 1e-9:
            self.reset()  # longer without features than a bridge: the next measurement starts afresh
        if self._t is not None:
            self._kf.predict(t_s - self._t)
        self._t = t_s
        self.bridged = False
        if points_px is not None:
            points = np.asarray(points_px, dtype=float)
            on_plane = pixels_to_plane(points, K, T_world_camera, plane_z_m)
            depth = T_world_camera[2, 3] - plane_z_m
            self._kf.update(on_plane.mean(axis=0)[:2], self.config.sigma_px * depth / math.sqrt(K[0, 0] * K[1, 1]))
            self._last = (t_s, on_plane, self._kf.position)
            return points_px
        if self._last is None:
            return None
        t_last, on_plane, centre = self._last
        moved = np.zeros(3)
        moved[:2] = self._kf.position - centre
        self.bridged = True
        return plane_to_pixels(on_plane + moved, K, T_world_camera)

    def image_velocity(self, sn, Z, T_world_camera) -> np.ndarray | None:
        """``ṡ_target`` (2N,) for the stacked normalised features ``sn`` (2N,) at depth ``Z`` (m; scalar or (N,)) seen
        from ``T_world_camera``: the target's estimated velocity as image motion (module docstring);
        None before the first measurement."""
        v = self.velocity_m_s
        if v is None:
            return None
        vc = T_world_camera[:3, :3].T @ np.array([v[0], v[1], 0.0])
        xy = np.asarray(sn, dtype=float).reshape(-1, 2)
        depth = np.asarray(Z, dtype=float).reshape(-1, 1)  # one depth, or one per point
        return (np.column_stack((vc[0] - xy[:, 0] * vc[2], vc[1] - xy[:, 1] * vc[2])) / depth).ravel()
