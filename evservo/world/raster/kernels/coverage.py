"""Exact area coverage of a polygon over the pixel grid, composited front to back (numba kernels).

Pixels follow docs/conventions.md: pixel (column k, row r) is the unit square centred on (k, r),
so the image of W × H pixels spans [−0.5, W − 0.5] × [−0.5, H − 0.5] in pixel coordinates.

Coverage: the fraction of a pixel's square inside the polygon, exact to rounding. Each edge is
cut into pieces at the row strips [r − ½, r + ½] and column boundaries k ± ½; a piece inside
pixel k with vertical extent dy and mean x gives that pixel ``dy·(k + ½ − x̄)`` and every pixel to
its right ``dy`` (signed by the edge's direction), accumulated into a row buffer whose running
sum along the row is the coverage (the signed-area accumulation of font rasterisers). The work is
proportional to the polygon's perimeter plus its area (one pass over the covered pixels).

Compositing: front to back with saturation. Each pixel keeps the colour gathered so far and the
area ``a`` already taken; a polygon covering a fraction c of it adds ``min(c, 1 − a)`` of its
colour (OpenGL's ``GL_SRC_ALPHA_SATURATE`` polygon antialiasing). That is exact where polygons
abut (the tiles of a robot's top, the faces of one box) and where an edge lies over something
that covers the rest of the pixel; where a hidden edge and a visible edge share one pixel, the
hidden surface's share is assumed disjoint from the visible one (an approximation, within that
pixel only). Faces made of several coloured parts go through :mod:`evservo.world.raster.kernels.parts`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..layout import EMPTY_HI, EMPTY_LO, LEFT_HI, LEFT_LO, RIGHT_HI, RIGHT_LO

SATURATED = 1.0 - 1e-9
"""A pixel whose taken area exceeds this is treated as fully covered (what is left is below 1e-9)."""
ONE = np.ones(1)


@njit(cache=True)
def clip_rect(xs, ys, n, x_lo, x_hi, y_lo, y_hi, ox, oy):  # pragma: no cover (jitted)
    """Sutherland–Hodgman: clip the convex polygon (xs, ys)[:n] to the rectangle; result in (xs, ys)
    (``ox``, ``oy``: scratch of the same size). Returns the new vertex count."""
    for side in range(4):
        m = 0
        for i in range(n):
            j = (i + 1) % n
            if side == 0:
                di, dj = xs[i] - x_lo, xs[j] - x_lo
            elif side == 1:
                di, dj = x_hi - xs[i], x_hi - xs[j]
            elif side == 2:
                di, dj = ys[i] - y_lo, ys[j] - y_lo
            else:
                di, dj = y_hi - ys[i], y_hi - ys[j]
            if di >= 0.0:
                ox[m], oy[m] = xs[i], ys[i]
                m += 1
            if (di >= 0.0) != (dj >= 0.0):
                t = di / (di - dj)
                ox[m], oy[m] = xs[i] + t * (xs[j] - xs[i]), ys[i] + t * (ys[j] - ys[i])
                m += 1
        n = m
        for i in range(n):
            xs[i], ys[i] = ox[i], oy[i]
        if n < 3:
            return 0
    return n


@njit(cache=True)
def accumulate_edge(x0, y0, x1, y1, sign, weights, buf, spans):  # pragma: no cover (jitted)
    """Add one edge's signed-area pieces, times each of ``weights`` (nw,), to ``buf`` (nw, H + 2,
    W + 3; rows and columns offset by 1) and widen the row's column span of its chain
    (``spans[r + 1]``, columns :data:`~evservo.world.raster.layout.LEFT_LO` …)."""
    if y0 == y1:
        return
    nw = weights.shape[0]
    direction = sign if y1 > y0 else -sign
    chain = LEFT_LO if direction > 0.0 else RIGHT_LO  # the left chain adds coverage, the right takes it away
    ya_all, yb_all = min(y0, y1), max(y0, y1)
    slope = (x1 - x0) / (y1 - y0)
    for r in range(int(math.floor(ya_all + 0.5)), int(math.floor(yb_all + 0.5)) + 1):
        ya, yb = max(ya_all, r - 0.5), min(yb_all, r + 0.5)
        if yb <= ya:
            continue
        dy = (yb - ya) * direction
        xa, xb = x0 + (ya - y0) * slope, x0 + (yb - y0) * slope
        xl, xr = min(xa, xb), max(xa, xb)
        kl, kr = int(math.floor(xl + 0.5)), int(math.floor(xr + 0.5))
        ri = r + 1
        if kl == kr:
            area = dy * (kl + 0.5 - 0.5 * (xl + xr))
            for c in range(nw):
                buf[c, ri, kl + 1] += weights[c] * area
                buf[c, ri, kl + 2] += weights[c] * (dy - area)
        else:
            per_x = dy / (xr - xl)
            x_start = xl
            for k in range(kl, kr + 1):
                x_end = min(xr, k + 0.5)
                d = (x_end - x_start) * per_x
                area = d * (k + 0.5 - 0.5 * (x_start + x_end))
                for c in range(nw):
                    buf[c, ri, k + 1] += weights[c] * area
                    buf[c, ri, k + 2] += weights[c] * (d - area)
                x_start = x_end
        if kl < spans[ri, chain]:
            spans[ri, chain] = kl
        if kr + 1 > spans[ri, chain + 1]:
            spans[ri, chain + 1] = kr + 1


@njit(cache=True)
def signed_area2(xs, ys, n):  # pragma: no cover (jitted)
    """Twice the shoelace area of (xs, ys)[:n] (negative for the winding that gives positive coverage)."""
    area2 = 0.0
    for i in range(n):
        j = (i + 1) % n
        area2 += xs[i] * ys[j] - xs[j] * ys[i]
    return area2


@njit(cache=True)
def _take(acc, taken, r, k, cover, colour):  # pragma: no cover (jitted)
    """One pixel covered by the fraction ``cover``; returns 1 if it became saturated."""
    a = taken[r, k]
    t = max(0.0, min(cover, 1.0 - a))
    if t <= 0.0:
        return 0
    for ch in range(acc.shape[0]):
        acc[ch, r, k] += t * colour[ch]
    taken[r, k] = a + t
    return 1 if (a < SATURATED and a + t >= SATURATED) else 0


@njit(cache=True)
def _run(acc, taken, r, k0, k1, cover, colour):  # pragma: no cover (jitted)
    """Pixels k0..k1 of row r, each covered by the same fraction ``cover`` (a polygon's interior);
    branch-free, on slices indexed from 0 (so that numba drops its negative-index checks and the
    loops vectorise). Returns how many became saturated."""
    t_row = taken[r, k0 : k1 + 1]
    n = t_row.size
    for ch in range(acc.shape[0]):
        c = colour[ch]
        a_row = acc[ch, r, k0 : k1 + 1]
        for k in range(n):
            a_row[k] += max(0.0, min(cover, 1.0 - t_row[k])) * c
    before, after = 0, 0
    for k in range(n):
        a = t_row[k]
        b = a + max(0.0, min(cover, 1.0 - a))
        before += a >= SATURATED
        after += b >= SATURATED
        t_row[k] = b
    return after - before


@njit(cache=True)
def fill_polygon(xs, ys, n, colour, work):  # pragma: no cover (jitted)
    """Composite the convex polygon (xs, ys)[:n] (pixel coordinates, inside [−1, W] × [−1, H]) of
    flat ``colour`` (C,) front to back into ``work`` (:class:`~evservo.world.raster.layout.WorkBuffers`):
    its ``acc`` and ``taken``; ``row_open`` and ``touch`` follow; ``buf`` and ``spans`` are used and
    left as they were (zero, empty).
    """
    acc, taken, row_open, touch, buf, spans = work.acc, work.taken, work.row_open, work.touch, work.buf, work.spans
    height, width = taken.shape
    area2 = signed_area2(xs, ys, n)
    if abs(area2) < 1e-12:
        return
    sign = 1.0 if area2 < 0.0 else -1.0  # coverage comes out positive for either winding
    y_min, y_max = ys[:n].min(), ys[:n].max()
    for i in range(n):
        j = (i + 1) % n
        accumulate_edge(xs[i], ys[i], xs[j], ys[j], sign, ONE, buf, spans)
    for r in range(int(math.floor(y_min + 0.5)), int(math.floor(y_max + 0.5)) + 1):
        ri = r + 1
        l_lo, l_hi, r_lo, r_hi = spans[ri, LEFT_LO], spans[ri, LEFT_HI], spans[ri, RIGHT_LO], spans[ri, RIGHT_HI]
        spans[ri, LEFT_LO], spans[ri, LEFT_HI], spans[ri, RIGHT_LO], spans[ri, RIGHT_HI] = (
            EMPTY_LO,
            EMPTY_HI,
            EMPTY_LO,
            EMPTY_HI,
        )
        lo, hi = min(l_lo, r_lo), max(l_hi, r_hi)
        if lo > hi:
            continue
        live = 0 <= r < height and row_open[r] > 0
        cover, newly = 0.0, 0
        # the interior (between the chains) has one coverage: the running sum after the left chain
        split = l_lo <= l_hi and r_lo <= r_hi and l_hi < r_lo
        k_end = l_hi if split else hi
        for k in range(lo, k_end + 1):
            cover += buf[0, ri, k + 1]
            buf[0, ri, k + 1] = 0.0
            if live and 0 <= k < width and cover > 1e-12:
                newly += _take(acc, taken, r, k, cover, colour)
        if split:
            k0, k1 = max(l_hi + 1, 0), min(r_lo - 1, width - 1)
            if live and k0 <= k1 and cover > 1e-12:
                newly += _run(acc, taken, r, k0, k1, cover, colour)
            for k in range(r_lo, hi + 1):
                cover += buf[0, ri, k + 1]
                buf[0, ri, k + 1] = 0.0
                if live and 0 <= k < width and cover > 1e-12:
                    newly += _take(acc, taken, r, k, cover, colour)
        if live:
            row_open[r] -= newly
            touch[r, 0], touch[r, 1] = min(touch[r, 0], max(lo, 0)), max(touch[r, 1], min(hi, width - 1))
