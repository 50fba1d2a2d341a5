"""Classical visual features: four points around the mobile robot's centre of gravity from
image moments of the conventional camera's image (the paper's stage 3).

Scene assumption (docs): a mid-grey table (intensity ~0.5) and a robot whose top is two-tone,
the front half bright (white), the rear half dark (black), on a dark body. The robot is every
pixel whose intensity differs from the table level by more than a threshold; the largest
connected component is kept.

Pixel frame: ``x`` = column (right), ``y`` = row (down), origin at the top-left pixel's centre.
Angles are measured in that frame from +x towards +y (clockwise on screen), in rad.

Orientation and its 180° ambiguity: the moment angle θ = ½ atan2(2μ11, μ20 − μ02) gives the
major axis only up to a half turn. The sign is taken from the two-tone top: the *front* is
the side of the centroid where the robot's bright pixels lie (their centroid projected on
the axis). When that is undecided (no bright pixels, or their centroid within
``ClassicalConfig.front_min_offset_px`` of the centre along the axis) the direction closest
to ``previous_orientation_rad`` is taken, or, without one, the moment angle in (−π/2, π/2].

The four points are built like the active visual features (pipeline AVF), in the same order:
``P1`` = front point on the major axis, ``P2`` = rear point, ``V1 = M + R90(P1 − M)``,
``V2 = M − R90(P1 − M)`` with ``R90(dx, dy) = (−dy, dx)`` (a +90° turn in the pixel frame,
+x → +y, clockwise on screen). The AVF's P1 (ON→OFF group, at the white/black boundary) also
lies toward the front of its P2 (OFF→ON, the tail), so both sources order alike; their
centres and scales differ, hence one ``s_d`` per source. ``P1``/``P2`` lie at ``±a`` from the
centroid, ``a = 2·sqrt(λ_max)`` the semi-major axis of the ellipse with the same second
moments (``a = L/√3`` for a rectangle of length ``L``).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..axis import elongation


@dataclass(frozen=True)
class ClassicalConfig:
    """Segmentation of the robot from the table.

    ``table_level``: table intensity in [0, 1], or ``None`` for the image median (the table
    covers most of the view). ``threshold``: |intensity − table_level| above which a pixel is
    the robot, in (0, 1). ``close_kernel_px``: side of the square morphological close that
    joins the two halves (0 = none). Components with fewer than ``min_area_px`` pixels or more
    than ``max_area_fraction`` of the image (e.g. the floor beyond the table edge) are ignored.
    ``front_min_offset_px``: the bright pixels' centroid must lie at least this far from the
    centre along the axis to decide which end is the front.
    """

    table_level: float | None = None
    threshold: float = 0.15
    close_kernel_px: int = 3
    min_area_px: int = 20
    max_area_fraction: float = 0.5
    front_min_offset_px: float = 0.5

    def __post_init__(self) -> None:
        if self.table_level is not None and not 0.0 <= self.table_level <= 1.0:
            raise ValueError(f"ClassicalConfig.table_level must be in [0, 1] or None, got {self.table_level!r}")
        if not 0.0 < self.threshold < 1.0:
            raise ValueError(f"ClassicalConfig.threshold must be in (0, 1), got {self.threshold!r}")
        if self.close_kernel_px < 0:
            raise ValueError(
                f"ClassicalConfig.close_kernel_px must be >= 0 (0 = no close), got {self.close_kernel_px!r}"
            )
        if self.min_area_px < 1:
            raise ValueError(f"ClassicalConfig.min_area_px must be >= 1, got {self.min_area_px!r}")
        if not 0.0 < self.max_area_fraction <= 1.0:
            raise ValueError(f"ClassicalConfig.max_area_fraction must be in (0, 1], got {self.max_area_fraction!r}")
        if not self.front_min_offset_px >= 0:
            raise ValueError(f"ClassicalConfig.front_min_offset_px must be >= 0, got {self.front_min_offset_px!r}")


@dataclass(frozen=True)
class ClassicalFeatures:
    """Four points (px) ``P1, P2, V1, V2`` (rows of ``points_px``, shape (4, 2)), the robot's
    centroid ``centre_px`` (2,), its heading ``orientation_rad`` in (−π, π] (direction of the
    front, pixel frame), its area in pixels, the semi-major axis ``semi_major_px`` and
    ``axis_confidence`` in [0, 1], the blob's elongation 1 − λ_min/λ_max (:mod:`evservo.axis`;
    0.56 for the robot's whole 0.18 × 0.12 m top)."""

    points_px: np.ndarray
    centre_px: np.ndarray
    orientation_rad: float
    area_px: int
    semi_major_px: float
    axis_confidence: float


def rot90_px(v) -> np.ndarray:
    """``R90(dx, dy) = (−dy, dx)``: +90° in the pixel frame (+x → +y, clockwise on screen)."""
    v = np.asarray(v, dtype=float)
    return np.stack((-v[..., 1], v[..., 0]), axis=-1)


def points_from_axis(centre_px, p1_px) -> np.ndarray:
    """The four feature points (4, 2) ``P1, P2, V1, V2`` from the centre M and the front point P1."""
    m = np.asarray(centre_px, dtype=float)
    d = np.asarray(p1_px, dtype=float) - m
    return np.stack((m + d, m - d, m + rot90_px(d), m - rot90_px(d)))


def _intensity(image: np.ndarray) -> np.ndarray:
    if image.dtype != np.uint8 or image.ndim != 3 or image.shape[2] not in (3, 4):
        raise ValueError(
            f"image must be a uint8 RGB (H, W, 3) or RGBA (H, W, 4) array, got dtype {image.dtype} shape {image.shape}"
        )
    gray = cv2.cvtColor(np.ascontiguousarray(image[..., :3]), cv2.COLOR_RGB2GRAY)
    return gray.astype(np.float32) / 255.0


def segment_robot(image: np.ndarray, cfg: ClassicalConfig = ClassicalConfig()) -> tuple[np.ndarray, np.ndarray] | None:
    """The robot's mask (H, W) bool and the image intensity (H, W) float in [0, 1], or None."""
    seg = _segment(image, cfg)
    return None if seg is None else seg[:2]


def _segment(image: np.ndarray, cfg: ClassicalConfig) -> tuple[np.ndarray, np.ndarray, float] | None:
    """:func:`segment_robot` and the table's intensity level it thresholded against (the image's median
    unless ``cfg.table_level`` fixes it), which the features use again."""
    intensity = _intensity(image)
    table = float(np.median(intensity)) if cfg.table_level is None else cfg.table_level
    binary = (np.abs(intensity - table) > cfg.threshold).astype(np.uint8)
    if cfg.close_kernel_px > 0:
        kernel = np.ones((cfg.close_kernel_px, cfg.close_kernel_px), np.uint8)
        binary = cv2.morphologyEx(binary, cv2.MORPH_CLOSE, kernel)
    count, labels, stats, _ = cv2.connectedComponentsWithStats(binary, connectivity=8)
    areas = stats[1:, cv2.CC_STAT_AREA]
    usable = (areas >= cfg.min_area_px) & (areas <= cfg.max_area_fraction * binary.size)
    if count <= 1 or not usable.any():
        return None
    label = 1 + int(np.argmax(np.where(usable, areas, -1)))
    return labels == label, intensity, table


def _front_sign(mask, intensity, table, centre, axis, cfg) -> float:
    """+1 if the bright pixels lie on the +axis side of the centre, −1 if on the other, 0 if undecided."""
    rows, cols = np.nonzero(mask & (intensity > table + cfg.threshold))
    if rows.size == 0:
        return 0.0
    offset = float((np.array([cols.mean(), rows.mean()]) - centre) @ axis)
    return 0.0 if abs(offset) < cfg.front_min_offset_px else float(np.sign(offset))


def classical_features(
    image: np.ndarray, cfg: ClassicalConfig = ClassicalConfig(), previous_orientation_rad: float | None = None
) -> ClassicalFeatures | None:
    """Features of the robot in an RGB(A) uint8 image, or None when nothing is segmented."""
    seg = _segment(image, cfg)
    if seg is None:
        return None
    mask, intensity, table = seg
    mom = cv2.moments(mask.astype(np.uint8), binaryImage=True)
    area = mom["m00"]
    centre = np.array([mom["m10"] / area, mom["m01"] / area])
    mu20, mu02, mu11 = mom["mu20"] / area, mom["mu02"] / area, mom["mu11"] / area
    theta = 0.5 * np.arctan2(2.0 * mu11, mu20 - mu02)
    lam_max = 0.5 * (mu20 + mu02) + np.sqrt(0.25 * (mu20 - mu02) ** 2 + mu11**2)
    axis = np.array([np.cos(theta), np.sin(theta)])
    sign = _front_sign(mask, intensity, table, centre, axis, cfg)
    if sign == 0.0 and previous_orientation_rad is not None:
        sign = 1.0 if np.cos(theta - previous_orientation_rad) >= 0 else -1.0
    if sign < 0:
        theta = theta + np.pi if theta <= 0 else theta - np.pi
        axis = -axis
    a = 2.0 * np.sqrt(lam_max)
    return ClassicalFeatures(
        points_px=points_from_axis(centre, centre + a * axis),
        centre_px=centre,
        orientation_rad=float(theta),
        area_px=int(round(area)),
        semi_major_px=float(a),
        axis_confidence=elongation(mu20, mu11, mu02),
    )
