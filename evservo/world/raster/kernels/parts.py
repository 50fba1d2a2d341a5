"""Faces made of several coloured parts, and the test that a region is covered already (numba kernels).

A face of a merged primitive (:mod:`evservo.world.raster.scene.merge`) is covered by convex parts of
different colours that abut one another. All parts go into one accumulation buffer with
C + 1 planes (coverage, and coverage × each colour channel), so that their shared edges cancel
exactly and a single pass over the rows composites the face: in each pixel the parts cover
``a_face`` of it with mean colour ``Σ colourᵢ·aᵢ / a_face``, taken with the same saturating rule
as one polygon (:mod:`evservo.world.raster.kernels.coverage`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..layout import EMPTY_HI, EMPTY_LO, LEFT_HI, LEFT_LO, RIGHT_HI, RIGHT_LO
from .coverage import SATURATED, accumulate_edge, signed_area2


@njit(cache=True)
def accumulate_part(xs, ys, n, weights, mbuf, spans, rows):  # pragma: no cover (jitted)
    """Add the convex part (xs, ys)[:n] (pixel coordinates) to ``mbuf`` with ``weights`` = (1, colour…);
    ``rows`` (2,) widens to the part's rows."""
    area2 = signed_area2(xs, ys, n)
    if abs(area2) < 1e-12:
        return
    sign = 1.0 if area2 < 0.0 else -1.0
    for i in range(n):
        j = (i + 1) % n
        accumulate_edge(xs[i], ys[i], xs[j], ys[j], sign, weights, mbuf, spans)
    rows[0] = min(rows[0], int(math.floor(ys[:n].min() + 0.5)))
    rows[1] = max(rows[1], int(math.floor(ys[:n].max() + 0.5)))


@njit(cache=True)
def accumulate_segment(x0, y0, x1, y1, sign, weights, mbuf, spans, rows, width, height):  # pragma: no cover (jitted)
    """Add one weighted segment of a face (:mod:`evservo.world.raster.scene.edges`; pixel coordinates, any
    extent) to ``mbuf``. Rows outside [−1, H] are dropped; a stretch left of x = −1 (right of x = W)
    moves onto that line, which gives the image's pixels the same coverage."""
    if y0 == y1:
        return
    t_a, t_b = (-1.0 - y0) / (y1 - y0), (height - y0) / (y1 - y0)
    t_lo, t_hi = max(0.0, min(t_a, t_b)), min(1.0, max(t_a, t_b))
    if t_lo >= t_hi:
        return
    xa, ya = x0 + t_lo * (x1 - x0), y0 + t_lo * (y1 - y0)
    xb, yb = x0 + t_hi * (x1 - x0), y0 + t_hi * (y1 - y0)
    # the stretch left of x = −1, between, right of x = W: at most three pieces, cut at c1 <= c2
    c1 = c2 = 1.0
    if xa != xb:
        t_left, t_right = (-1.0 - xa) / (xb - xa), (width - xa) / (xb - xa)
        c1 = min(max(min(t_left, t_right), 0.0), 1.0)
        c2 = min(max(max(t_left, t_right), 0.0), 1.0)
    for k in range(3):
        s0 = 0.0 if k == 0 else (c1 if k == 1 else c2)
        s1 = c1 if k == 0 else (c2 if k == 1 else 1.0)
        if s1 <= s0:
            continue
        px0, py0 = xa + s0 * (xb - xa), ya + s0 * (yb - ya)
        px1, py1 = xa + s1 * (xb - xa), ya + s1 * (yb - ya)
        mid = 0.5 * (px0 + px1)
        if mid < -1.0:
            px0 = px1 = -1.0
        elif mid > width:
            px0 = px1 = width + 0.0
        accumulate_edge(px0, py0, px1, py1, sign, weights, mbuf, spans)
    rows[0] = min(rows[0], int(math.floor(min(ya, yb) + 0.5)))
    rows[1] = max(rows[1], int(math.floor(max(ya, yb) + 0.5)))


@njit(cache=True)
def composite_parts(work):  # pragma: no cover (jitted)
    """Composite what :func:`accumulate_part` and :func:`accumulate_segment` gathered in ``work.mbuf``
    over ``work.rows`` (first, last), front to back, into ``work``
    (:class:`~evservo.world.raster.layout.WorkBuffers`); leaves ``mbuf`` zero, ``spans`` and ``rows`` empty."""
    acc, taken, row_open, touch = work.acc, work.taken, work.row_open, work.touch
    mbuf, spans, rows = work.mbuf, work.spans, work.rows
    channels, height, width = acc.shape
    run = np.zeros(channels + 1)
    for r in range(rows[0], rows[1] + 1):
        ri = r + 1
        lo, hi = min(spans[ri, LEFT_LO], spans[ri, RIGHT_LO]), max(spans[ri, LEFT_HI], spans[ri, RIGHT_HI])
        spans[ri, LEFT_LO], spans[ri, LEFT_HI], spans[ri, RIGHT_LO], spans[ri, RIGHT_HI] = (
            EMPTY_LO,
            EMPTY_HI,
            EMPTY_LO,
            EMPTY_HI,
        )
        if lo > hi:
            continue
        live = 0 <= r < height and row_open[r] > 0
        run[:] = 0.0
        newly = 0
        for k in range(lo, hi + 1):
            for c in range(channels + 1):
                run[c] += mbuf[c, ri, k + 1]
                mbuf[c, ri, k + 1] = 0.0
            cover = run[0]
            if live and 0 <= k < width and cover > 1e-12:
                a = taken[r, k]
                t = min(min(cover, 1.0), 1.0 - a)
                if t > 0.0:
                    scale = t / cover
                    for c in range(channels):
                        acc[c, r, k] += run[c + 1] * scale
                    taken[r, k] = a + t
                    if a + t >= SATURATED:
                        newly += 1
        if live:
            row_open[r] -= newly
            touch[r, 0], touch[r, 1] = min(touch[r, 0], max(lo, 0)), max(touch[r, 1], min(hi, width - 1))
    rows[0], rows[1] = EMPTY_LO, EMPTY_HI


@njit(cache=True)
def region_saturated(taken, row_open, u0, u1, v0, v1):  # pragma: no cover (jitted)
    """True when every pixel with column in [u0, u1] and row in [v0, v1] (clamped to the image) is
    already fully covered: whatever lies behind there cannot show."""
    height, width = taken.shape
    for r in range(max(v0, 0), min(v1, height - 1) + 1):
        if row_open[r] == 0:
            continue
        for k in range(max(u0, 0), min(u1, width - 1) + 1):
            if taken[r, k] < SATURATED:
                return False
    return True
