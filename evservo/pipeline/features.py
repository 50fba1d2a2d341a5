"""Active visual features (AVF) of the tracked cluster (paper section 3.1, Fig. 6).

Tracked cluster: the live cluster of ``FeatureConfig.tracked_class`` with the most
members in the feature window (``t`` in ``(now − window_us, now]``); the previously
tracked cluster is kept while it is live and still has members in the window, so the
features do not flicker between two clusters of similar size (ties: lower id).

From its members in the window (image frame: pixels, x right, y down):

- P1 = median (x, y) of the ON→OFF group, P2 = median (x, y) of the OFF→ON group
  (exact medians, x and y separately; for an even count the mean of the two middle values);
- M = (P1 + P2) / 2, the centre; ``axis_length_px`` = |P2 − P1|;
- ``orientation_rad`` = atan2(P1y − P2y, P1x − P2x), in (−π, π], image frame: the axis
  points from P2 to P1, i.e. to the object's front for a bright-front top;
- V1 = M + R₉₀ (P1 − M) and V2 = M − R₉₀ (P1 − M) with R₉₀(dx, dy) = (−dy, dx):
  the virtual points on the perpendicular through M at distance |P2 − P1| / 2.
  (V1 is P1 turned by +90° about M; with y down that is clockwise on screen.) This is the
  same order and rotation as ``evservo.control.classical.points_from_axis``, so the AVF
  and the classical features describe the object the same way.

``axis_confidence`` (:mod:`evservo.axis`): how well the AVF measures its orientation, the
elongation along P1P2 of the groups' moments about M, ``A = ¼ d dᵀ + ½ (C₁ + C₂)`` with
``d = P1 − P2`` and ``C_g`` the covariance of group g's members (px²): near 1 when the two
groups are compact and far apart, 0 when their spread across P1P2 reaches their separation
(a median that moves along a long edge then turns the axis).

The AVF is valid only when both groups hold at least ``min_per_group`` members and
P1 ≠ P2; otherwise there is none (``None``). For a two-tone object whose bright half
leads (see docs), ON→OFF members lie on the bright/dark boundary and OFF→ON members on
the trailing edge, so P1 leads P2 and the orientation is the heading.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba as nb
import numpy as np

from ..axis import axis_confidence_of as _axis_confidence_of
from .clusters import WindowMembers
from .config import FeatureConfig

ON_OFF, OFF_ON = 0, 1
POINT_NAMES = ("P1", "P2", "V1", "V2")
"""The four feature points, in the order of :attr:`AVF.points_px` (and of the classical features)."""


@dataclass(frozen=True)
class AVF:
    """Active visual features at time ``t_us`` (µs): four image points in pixels.

    ``points_px`` (4, 2) float64 rows P1, P2, V1, V2 as (x, y); ``centre_px`` (2,) is M.
    ``axis_confidence`` in [0, 1]: how well the features measure ``orientation_rad``
    (:mod:`evservo.axis`; 0 when unknown, e.g. an AVF built from two points alone).
    """

    points_px: np.ndarray
    centre_px: np.ndarray
    orientation_rad: float
    axis_length_px: float
    cluster_id: int
    n_on_off: int
    n_off_on: int
    t_us: int
    axis_confidence: float = 0.0

    @property
    def feature_vector_px(self) -> np.ndarray:
        """s in pixels: (x1, y1, …, x4, y4) of P1, P2, V1, V2."""
        return self.points_px.reshape(-1)


def avf_from_points(
    p1, p2, cluster_id: int = -1, n_on_off: int = 0, n_off_on: int = 0, t_us: int = 0, axis_confidence: float = 0.0
) -> AVF | None:
    """The AVF built from the two median points P1 (ON→OFF) and P2 (OFF→ON), pixels; None if P1 = P2.
    ``axis_confidence`` in [0, 1] is stored as given (the caller knows the moments behind the points)."""
    p1x, p1y = float(p1[0]), float(p1[1])
    p2x, p2y = float(p2[0]), float(p2[1])
    dx, dy = p1x - p2x, p1y - p2y
    length = math.hypot(dx, dy)
    if not length > 0.0:
        return None
    mx, my = 0.5 * (p1x + p2x), 0.5 * (p1y + p2y)
    hx, hy = -0.5 * dy, 0.5 * dx  # R90 (P1 − M)
    points = np.array([[p1x, p1y], [p2x, p2y], [mx + hx, my + hy], [mx - hx, my - hy]])
    centre = np.array([mx, my])
    points.setflags(write=False)
    centre.setflags(write=False)
    return AVF(
        points,
        centre,
        math.atan2(dy, dx),
        length,
        int(cluster_id),
        int(n_on_off),
        int(n_off_on),
        int(t_us),
        float(axis_confidence),
    )


@nb.njit(cache=True, nogil=True)
def _median_of_histogram(h):
    """Exact median of the values whose counts per integer value are ``h``."""
    n = 0
    for v in range(h.shape[0]):
        n += h[v]
    k1 = (n - 1) // 2
    k2 = n // 2
    cum = 0
    v1 = -1
    for v in range(h.shape[0]):
        cum += h[v]
        if v1 < 0 and cum > k1:
            v1 = v
        if cum > k2:
            return 0.5 * (v1 + v)
    return np.nan


@nb.njit(cache=True, nogil=True)
def _select_and_medians(ids, last_t, count, hist_x, hist_y, now, lifetime, previous_id, out):
    """Pick the tracked slot; write P1x, P1y, P2x, P2y, n_on_off, n_off_on to ``out``; return the slot or −1."""
    chosen = -1
    for s in range(ids.shape[0]):
        if ids[s] < 0 or count[s] <= 0 or now - last_t[s] > lifetime:
            continue
        if ids[s] == previous_id:
            chosen = s
            break
        if chosen < 0 or count[s] > count[chosen] or (count[s] == count[chosen] and ids[s] < ids[chosen]):
            chosen = s
    if chosen < 0:
        return -1
    for g in range(2):
        out[2 * g] = _median_of_histogram(hist_x[chosen, g])
        out[2 * g + 1] = _median_of_histogram(hist_y[chosen, g])
        n = 0
        for v in range(hist_x.shape[2]):
            n += hist_x[chosen, g, v]
        out[4 + g] = n
    return chosen


@nb.njit(cache=True, nogil=True)
def _group_moments(ring_xyg, ring_slot, ring_state, slot, out):
    """Per group g of slot ``slot``'s members in the ring: ``out[g]`` = (n, Σx, Σy, Σx², Σxy, Σy²) (px)."""
    out[:] = 0.0
    mask = ring_slot.shape[0] - 1
    head, size = ring_state[0], ring_state[1]
    for j in range(size):
        k = (head + j) & mask
        if ring_slot[k] != slot:
            continue
        x, y, g = np.float64(ring_xyg[0, k]), np.float64(ring_xyg[1, k]), ring_xyg[2, k]
        out[g, 0] += 1.0
        out[g, 1] += x
        out[g, 2] += y
        out[g, 3] += x * x
        out[g, 4] += x * y
        out[g, 5] += y * y


def avf_axis_confidence(p1, p2, sums) -> float:
    """The AVF's axis confidence (module docstring) from P1, P2 (px) and the groups' sums ``sums``
    (2, 6): (n, Σx, Σy, Σx², Σxy, Σy²) of the ON→OFF and the OFF→ON members (px). In Python floats
    (``A = ¼ d dᵀ + ½ (C₁ + C₂)`` entry by entry): it runs on every packet with an AVF."""
    dx, dy = float(p1[0]) - float(p2[0]), float(p1[1]) - float(p2[1])
    a00, a01, a11 = 0.25 * (dx * dx), 0.25 * (dx * dy), 0.25 * (dy * dy)
    for n, sx, sy, sxx, sxy, syy in np.asarray(sums, dtype=float).tolist():
        if n <= 0:
            return 0.0
        mx, my = sx / n, sy / n
        cxy = sxy / n - mx * my
        a00 += 0.5 * (sxx / n - mx * mx)
        a01 += 0.5 * cxy
        a11 += 0.5 * (syy / n - my * my)
    return _axis_confidence_of(a00, a01, a01, a11, dx, dy)


class FeatureExtractor:
    """Keeps the tracked cluster across packets and builds its AVF at the end of each packet."""

    def __init__(self, cfg: FeatureConfig) -> None:
        self._cfg = cfg
        self._tracked_id = -1
        self._out = np.zeros(6, dtype=np.float64)
        self._sums = np.zeros((2, 6), dtype=np.float64)

    @property
    def tracked_id(self) -> int:
        """Id of the tracked cluster (−1 when none)."""
        return self._tracked_id

    def reconfigure(self, cfg: FeatureConfig) -> None:
        if cfg.tracked_class != self._cfg.tracked_class:
            self._tracked_id = -1
        self._cfg = cfg

    def reset(self) -> None:
        self._tracked_id = -1

    def update(self, members: WindowMembers, now_us: int) -> AVF | None:
        """The AVF at ``now_us`` from the member window of the tracked class (None when invalid)."""
        out = self._out
        slot = _select_and_medians(
            members.ids,
            members.last_t_us,
            members.count,
            members.hist_x,
            members.hist_y,
            np.int64(now_us),
            np.int64(members.lifetime_us),
            np.int64(self._tracked_id),
            out,
        )
        if slot < 0:
            self._tracked_id = -1
            return None
        self._tracked_id = int(members.ids[slot])
        n_on_off, n_off_on = int(out[4]), int(out[5])
        if min(n_on_off, n_off_on) < self._cfg.min_per_group:
            return None
        _group_moments(members.ring_xyg, members.ring_slot, members.ring_state, np.int32(slot), self._sums)
        confidence = avf_axis_confidence(out[0:2], out[2:4], self._sums)
        return avf_from_points(out[0:2], out[2:4], self._tracked_id, n_on_off, n_off_on, now_us, confidence)
