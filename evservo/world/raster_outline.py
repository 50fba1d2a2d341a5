"""The outline of a one-coloured convex primitive in the image (numba kernels).

The front faces of a convex polyhedron tile its silhouette, and the silhouette of a convex body
wholly in front of the camera is the convex hull of its projected vertices (a central projection
keeps convexity on one side of the camera's plane). So a primitive of one colour is drawn as a
single polygon, its outline, instead of one polygon per front face: exact, and one pass for a
56-sided cylinder instead of 29.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def _cross(ox, oy, ax, ay, bx, by):  # pragma: no cover (jitted)
    return (ax - ox) * (by - oy) - (ay - oy) * (bx - ox)


@njit(cache=True)
def outline(vc, v0, nv, intr, px, py):  # pragma: no cover (jitted)
    """Convex hull (Andrew's monotone chain) of the projected vertices ``vc[v0:v0+nv]`` (camera
    frame, all in front of the near plane), into (px, py) (capacity ≥ nv + 1); returns its size."""
    fx, fy, cx, cy = intr[0], intr[1], intr[2], intr[3]
    us, vs = np.empty(nv), np.empty(nv)
    for k in range(nv):
        z = vc[v0 + k, 2]
        us[k], vs[k] = fx * vc[v0 + k, 0] / z + cx, fy * vc[v0 + k, 1] / z + cy
    idx = np.argsort(us + 1e-12 * vs)  # ties in u broken by v
    m = 0
    for t in range(nv):  # lower hull
        k = idx[t]
        while m >= 2 and _cross(px[m - 2], py[m - 2], px[m - 1], py[m - 1], us[k], vs[k]) <= 0.0:
            m -= 1
        px[m], py[m] = us[k], vs[k]
        m += 1
    lower = m + 1
    for t in range(nv - 2, -1, -1):  # upper hull
        k = idx[t]
        while m >= lower and _cross(px[m - 2], py[m - 2], px[m - 1], py[m - 1], us[k], vs[k]) <= 0.0:
            m -= 1
        px[m], py[m] = us[k], vs[k]
        m += 1
    return m - 1  # the last point repeats the first


@njit(cache=True)
def covers_image(px, py, n, width, height):  # pragma: no cover (jitted)
    """True when the convex polygon (px, py)[:n] contains the whole image [−½, W − ½] × [−½, H − ½]."""
    area2 = 0.0
    for i in range(n):
        j = (i + 1) % n
        area2 += px[i] * py[j] - px[j] * py[i]
    if area2 == 0.0:
        return False
    for corner in range(4):
        x = -0.5 if corner % 2 == 0 else width - 0.5
        y = -0.5 if corner < 2 else height - 0.5
        for i in range(n):
            j = (i + 1) % n
            if _cross(px[i], py[i], px[j], py[j], x, y) * area2 < 0.0:
                return False
    return True
