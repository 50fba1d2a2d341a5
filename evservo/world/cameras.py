"""Pinhole cameras in the pybullet world: specs, intrinsics, pose → view matrix, rendering.

Poses follow docs/conventions.md: ``T_world_camera`` (4×4) maps camera coordinates to
world, camera axes as OpenCV (z forward, x right, y down). pybullet/OpenGL cameras look
down their −z with y up, so the view matrix is ``inv(T_world_camera @ diag(1, −1, −1, 1))``.

Pixels: origin at the centre of the top-left pixel, x to the right, y down, so the
principal point of a W × H image is ((W − 1)/2, (H − 1)/2) and
``u = fx·X/Z + cx``, ``v = fy·Y/Z + cy``. :func:`render` returns ``(H, W, 3)`` uint8 arrays
whose row 0 is the top of the image, which this mapping matches (a test checks it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pybullet as p

_OPENCV_TO_OPENGL = np.diag([1.0, -1.0, -1.0, 1.0])


@dataclass(frozen=True)
class CameraSpec:
    """A pinhole camera: ``width`` × ``height`` pixels, ``fov_deg`` the *vertical* field of view
    (degrees, as pybullet's projection takes it; pixels are square, so the horizontal one
    follows from the aspect ratio), clipping planes ``near_m`` < ``far_m`` in metres."""

    width: int
    height: int
    fov_deg: float
    near_m: float = 0.01
    far_m: float = 5.0

    def __post_init__(self) -> None:
        for name in ("width", "height"):
            value = getattr(self, name)
            if not isinstance(value, (int, np.integer)) or not 1 <= int(value) <= 4096:
                raise ValueError(f"CameraSpec.{name} must be an integer in 1..4096 pixels, got {value!r}")
        if not 1.0 <= self.fov_deg <= 170.0:
            raise ValueError(
                f"CameraSpec.fov_deg (vertical field of view) must be in [1, 170] degrees, got {self.fov_deg!r}"
            )
        if not 0.0 < self.near_m < self.far_m:
            raise ValueError(f"CameraSpec needs 0 < near_m < far_m, got near_m={self.near_m!r}, far_m={self.far_m!r}")

    @property
    def focal_px(self) -> float:
        """Focal length in pixels (fx = fy), from the vertical field of view."""
        return 0.5 * self.height / math.tan(math.radians(self.fov_deg) / 2.0)

    def intrinsics(self) -> np.ndarray:
        """The 3×3 camera matrix K (pixels), principal point at the image centre."""
        f = self.focal_px
        return np.array([[f, 0.0, (self.width - 1) / 2.0], [0.0, f, (self.height - 1) / 2.0], [0.0, 0.0, 1.0]])


DVS128_PIXEL_PITCH_M = 40e-6
DVS128_LENS_FOCAL_M = 4.5e-3
DVS128_FOV_DEG = math.degrees(2.0 * math.atan(128 * DVS128_PIXEL_PITCH_M / 2.0 / DVS128_LENS_FOCAL_M))
"""59.3°: 128 pixels of 40 µm (5.12 mm) behind a 4.5 mm lens; the DVS128 is square, so vertical = horizontal."""

DVS128_SPEC = CameraSpec(width=128, height=128, fov_deg=DVS128_FOV_DEG, near_m=0.02, far_m=5.0)
"""The DVS128 with its 4.5 mm lens: 128 × 128 pixels, 59.3° field of view."""

RGB_SPEC = CameraSpec(width=320, height=240, fov_deg=45.0, near_m=0.02, far_m=5.0)
"""The conventional hand camera, rendered at 320 × 240, 45° vertical (its pipeline: world.frame_camera)."""


def _check_pose(T_world_camera: np.ndarray) -> np.ndarray:
    T = np.asarray(T_world_camera, dtype=np.float64)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise ValueError(f"T_world_camera must be a finite 4×4 homogeneous matrix, got shape {T.shape}")
    return T


def view_matrix(T_world_camera: np.ndarray) -> list[float]:
    """pybullet's view matrix (16 floats, column-major) for an OpenCV-convention camera pose."""
    T = _check_pose(T_world_camera)
    T_gl = T @ _OPENCV_TO_OPENGL
    world_to_gl = np.linalg.inv(T_gl)
    return world_to_gl.flatten(order="F").tolist()


def projection_matrix(spec: CameraSpec) -> list[float]:
    """pybullet's projection matrix (16 floats, column-major) that renders ``spec.intrinsics()`` exactly.

    Built from K rather than from the FOV so that the TinyRenderer image obeys the pixel
    convention above: the TinyRenderer samples pixel (column k, row r) at screen coordinates
    (k, H − 1 − r) with NDC [−1, 1] mapped to [0, W] × [0, H], i.e. half a pixel left of and
    below the pixel centre. A plain symmetric frustum (``computeProjectionMatrixFOV``) would
    therefore show every point half a pixel right of and above where K puts it; the
    principal point is moved by that half pixel here (measured and tested in test_world.py).
    """
    K = spec.intrinsics()
    w, h, n, f = spec.width, spec.height, spec.near_m, spec.far_m
    P = np.zeros((4, 4))
    P[0, 0] = 2.0 * K[0, 0] / w
    P[0, 2] = 1.0 - 2.0 * K[0, 2] / w  # nominal cx − 0.5 undoes the sampling offset in x
    P[1, 1] = 2.0 * K[1, 1] / h
    P[1, 2] = 2.0 * (K[1, 2] + 1.0) / h - 1.0  # nominal cy + 0.5 undoes it in y (rows run downwards)
    P[2, 2] = -(f + n) / (f - n)
    P[2, 3] = -2.0 * f * n / (f - n)
    P[3, 2] = -1.0
    return P.flatten(order="F").tolist()


def render(client: int, spec: CameraSpec, T_world_camera: np.ndarray) -> np.ndarray:
    """Render the scene of pybullet ``client`` from ``T_world_camera``: RGB uint8 ``(H, W, 3)``.

    Uses the TinyRenderer (CPU, deterministic) with flat lighting: full ambient, no diffuse,
    no specular, no shadow, so each surface renders as its material colour whatever its
    orientation — the two-tone top and the table come out as uniform intensities.
    """
    _, _, rgba, _, _ = p.getCameraImage(
        spec.width,
        spec.height,
        viewMatrix=view_matrix(T_world_camera),
        projectionMatrix=projection_matrix(spec),
        renderer=p.ER_TINY_RENDERER,
        shadow=0,
        lightAmbientCoeff=1.0,
        lightDiffuseCoeff=0.0,
        lightSpecularCoeff=0.0,
        flags=p.ER_NO_SEGMENTATION_MASK,
        physicsClientId=client,
    )
    image = np.asarray(rgba, dtype=np.uint8).reshape(spec.height, spec.width, 4)
    return np.ascontiguousarray(image[:, :, :3])


def project_points(
    K: np.ndarray, T_world_camera: np.ndarray, points_world: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Pinhole projection of world points (N, 3) in metres: ``(pixels (N, 2) as (u, v), depth (N,) m)``.

    Depth is the camera-frame Z. Points with depth ≤ 0 (behind the camera) get NaN pixels.
    No clipping to the image: check ``0 ≤ u ≤ W − 1`` and ``0 ≤ v ≤ H − 1`` yourself.
    """
    T = _check_pose(T_world_camera)
    K = np.asarray(K, dtype=np.float64)
    if K.shape != (3, 3):
        raise ValueError(f"K must be a 3×3 intrinsics matrix, got shape {K.shape}")
    pts = np.asarray(points_world, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"points_world must have shape (N, 3) in metres, got {pts.shape}")
    R, t = T[:3, :3], T[:3, 3]
    cam = (pts - t) @ R  # R^T (p - t), row-wise
    depth = cam[:, 2].copy()
    with np.errstate(divide="ignore", invalid="ignore"):
        uvw = cam @ K.T
        pixels = uvw[:, :2] / uvw[:, 2:3]
    pixels[depth <= 0] = np.nan
    return pixels, depth
