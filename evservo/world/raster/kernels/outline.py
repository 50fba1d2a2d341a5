"""The outline of a one-coloured convex primitive in the image (numba kernels).

The front faces of a convex polyhedron tile its silhouette, and the silhouette of a convex body
wholly in front of the camera is the convex hull of its projected vertices (a central projection
keeps convexity on one side of the camera's plane). So a primitive of one colour is drawn as a
single polygon, its outline, instead of one polygon per front face: exact, and one pass for a
56-sided cylinder instead of 29. The outlines also tell what is hidden: a primitive behind another
(by the order of :mod:`evservo.world.raster.kernels.order`) whose projected vertices all lie in that one's
outline cannot show (the wheels and the chassis under the robot's top, seen from above).
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def _cross(ox, oy, ax, ay, bx, by):  # pragma: no cover (jitted)
    return (ax - ox) * (by - oy) - (ay - oy) * (bx - ox)


@njit(cache=True)
def project(vc, v0, nv, camera, us, vs):  # pragma: no cover (jitted)
    """Pixel coordinates (us, vs)[:nv] of the camera-frame points ``vc[v0:v0+nv]`` (all with z > 0)
    through ``camera`` (:class:`~evservo.world.raster.layout.Intrinsics`)."""
    fx, fy, cx, cy = camera.fx, camera.fy, camera.cx, camera.cy
    for k in range(nv):
        z = vc[v0 + k, 2]
        us[k], vs[k] = fx * vc[v0 + k, 0] / z + cx, fy * vc[v0 + k, 1] / z + cy


@njit(cache=True)
def all_inside(us, vs, nv, px, py, n):  # pragma: no cover (jitted)
    """True when every point (us, vs)[:nv] lies inside (or on) the convex polygon (px, py)[:n]."""
    area2 = 0.0
    for i in range(n):
        j = (i + 1) % n
        area2 += px[i] * py[j] - px[j] * py[i]
    if area2 == 0.0:
        return False
    for i in range(n):
        j = (i + 1) % n
        for k in range(nv):
            if _cross(px[i], py[i], px[j], py[j], us[k], vs[k]) * area2 < 0.0:
                return False
    return True


@njit(cache=True)
def outline(us, vs, nv, px, py):  # pragma: no cover (jitted)
    """Convex hull (Andrew's monotone chain) of the points (us, vs)[:nv], into (px, py) (capacity
    ≥ nv + 1); returns its size."""
    idx = np.argsort(us[:nv] + 1e-12 * vs[:nv])  # ties in u broken by v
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
