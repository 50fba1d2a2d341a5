"""A one-dimensional model of a DVS pixel's events as the textured top slides under it, with area
coverage: the reference the textured-top tests compare the closed loop against.

A pixel is a square of side ``p`` (m, its footprint on the top's plane) at lateral offset ``y``
(robot frame, m); the top's boxes come from the URDF (not from the generator or the renderer). As the
robot moves forward by ``s``, the pixel sees the mean luma of the top over its footprint; an ideal
pixel (threshold ``θ`` in log units, no mismatch, no noise) emits an event each time its log
intensity moves ``θ`` from its reference. Nothing here uses evservo's renderer or sensor code.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np

LUMA = np.array([0.299, 0.587, 0.114])
TABLE_LUMA = 0.5
LOG_EPS = 1e-3  # the DVS model's log offset (evservo.sensor.SensorConfig.log_eps)


def top_boxes(urdf_path) -> list[tuple[float, float, float, float, float]]:
    """(x_lo, x_hi, y_lo, y_hi, luma) of the boxes forming a robot's top surface (robot frame, m)."""
    root = ET.parse(urdf_path).getroot()
    boxes = []
    for visual in root.find("link").iter("visual"):
        box = visual.find("geometry/box")
        if box is None:
            continue
        x, y, z = (float(v) for v in visual.find("origin").get("xyz").split())
        sx, sy, sz = (float(v) for v in box.get("size").split())
        rgba = np.array([float(v) for v in visual.find("material/color").get("rgba").split()])
        boxes.append((x - sx / 2, x + sx / 2, y - sy / 2, y + sy / 2, z + sz / 2, float(LUMA @ rgba[:3])))
    top_z = max(b[4] for b in boxes)
    return [(b[0], b[1], b[2], b[3], b[5]) for b in boxes if math.isclose(b[4], top_z)]


@dataclass(frozen=True)
class Transition:
    """A polarity change: the run began at ``start_m`` and ended at ``end_m`` of the robot's travel
    past the pixel's start position (m); ``dp`` +1 OFF→ON, −1 ON→OFF."""

    start_m: float
    end_m: float
    dp: int

    @property
    def length_m(self) -> float:
        return self.end_m - self.start_m


def pixel_luma(boxes, y: float, p: float, s: np.ndarray, x0: float = 0.1) -> np.ndarray:
    """Mean luma over a pixel of side ``p`` whose centre sits ``x0`` ahead of the robot's centre at
    travel 0, at lateral offset ``y``, for each travel in ``s`` (m); quadrature 41 × 11 points.

    A quadrature point takes the luma of the last box (in URDF order) that holds it, x_lo <= x < x_hi and
    y_lo <= y < y_hi, else the table's. Per row of points (one y), the boxes holding that y paint a
    piecewise-constant function of x, looked up by bisection: the same values as testing every point
    against every box, about ten times sooner."""
    us, vs = np.linspace(-p / 2, p / 2, 41), np.linspace(-p / 2, p / 2, 11) + y
    x = x0 - s[:, None] + us[None, :]
    luma = np.empty((s.size, us.size, vs.size))
    for j, v in enumerate(vs):
        active = [b for b in boxes if b[2] <= v < b[3]]
        edges = np.unique([e for b in active for e in b[:2]])
        values = np.full(max(edges.size - 1, 0), TABLE_LUMA)
        for x_lo, x_hi, _, _, value in active:  # in order: a later box paints over an earlier one
            values[(edges[:-1] >= x_lo) & (edges[:-1] < x_hi)] = value
        idx = np.searchsorted(edges, x, side="right") - 1
        inside = (idx >= 0) & (idx < values.size)
        row = np.full(x.shape, TABLE_LUMA)
        row[inside] = values[idx[inside]]
        luma[:, :, j] = row
    return luma.mean(axis=(1, 2))


def transitions(boxes, y: float, p: float, theta: float = 0.2, ds: float = 1e-5) -> list[Transition]:
    """The pixel's transitions as the whole top slides past it (travel 0 to 0.22 m)."""
    s = np.arange(0.0, 0.22, ds)
    L = np.log(pixel_luma(boxes, y, p, s) + LOG_EPS)
    ref, pol, run_start, out = L[0], None, None, []
    for si, li in zip(s, L):
        while abs(li - ref) >= theta:
            q = 1 if li > ref else 0
            ref += theta if q else -theta
            if pol is not None and q != pol:
                out.append(Transition(run_start, si, 1 if q else -1))
            if q != pol:
                pol, run_start = q, si
    return out
