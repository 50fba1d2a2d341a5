"""Visual primitives as convex polyhedra, for the fast renderer (:mod:`evservo.world.raster`).

Each pybullet visual primitive becomes a :class:`Polyhedron` in its own shape frame (metres; the
frame pybullet's ``getVisualShapeData`` places in the link frame): a box exactly, a cylinder as an
N-gon prism along its z, a sphere (and a capsule) as a latitude-longitude polyhedron. Curved
shapes put their vertices on the radius ``2r / (1 + cos(π/N))``, between the circumscribed and
the inscribed polygon, so that the silhouette never strays more than ``r·(1 − cos(π/N)) /
(1 + cos(π/N)) ≈ r·(π/N)²/4`` from the true circle; N is the smallest multiple of 4 (≥ 8) that
keeps that under the tolerance (:func:`facets_for`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import pybullet as p

MAX_FACETS = 256
"""Upper bound on N (facets around a curved primitive); reached only for radii ≥ 0.13 m at a 2e-5 m tolerance."""


@dataclass(frozen=True)
class Polyhedron:
    """A convex polyhedron: ``vertices`` (V, 3) m; ``faces``: tuple of vertex-index loops,
    counter-clockwise seen from outside; ``normals`` (F, 3) outward unit normals; ``offsets`` (F,)
    m, so that a point x is inside when ``normals @ x <= offsets`` for every face."""

    vertices: np.ndarray
    faces: tuple
    normals: np.ndarray
    offsets: np.ndarray

    def transformed(self, T: np.ndarray) -> Polyhedron:
        """The same polyhedron moved by the 4×4 rigid transform ``T`` (new frame ← shape frame)."""
        R, t = T[:3, :3], T[:3, 3]
        normals = self.normals @ R.T
        vertices = self.vertices @ R.T + t
        return Polyhedron(vertices, self.faces, normals, self.offsets + normals @ t)


def newell(pts: np.ndarray) -> np.ndarray:
    """Σ pᵢ × pᵢ₊₁ over a closed polygon (k, 3): twice its area times its unit normal (Newell's method)."""
    nxt = np.roll(pts, -1, axis=0)
    return np.array(
        [
            (pts[:, 1] * nxt[:, 2] - pts[:, 2] * nxt[:, 1]).sum(),
            (pts[:, 2] * nxt[:, 0] - pts[:, 0] * nxt[:, 2]).sum(),
            (pts[:, 0] * nxt[:, 1] - pts[:, 1] * nxt[:, 0]).sum(),
        ]
    )


def _oriented(vertices: np.ndarray, loops: list) -> Polyhedron:
    """Orient each face loop outward (Newell normal against the centroid) and attach the planes."""
    centre = vertices.mean(axis=0)
    faces, normals, offsets = [], [], []
    for loop in loops:
        pts = vertices[list(loop)]
        n = newell(pts)
        if n @ (pts.mean(axis=0) - centre) < 0:
            loop, n = tuple(reversed(loop)), -n
        n = n / np.linalg.norm(n)
        faces.append(tuple(int(i) for i in loop))
        normals.append(n)
        offsets.append(float(n @ pts.mean(axis=0)))
    return Polyhedron(vertices, tuple(faces), np.array(normals), np.array(offsets))


def facets_for(radius_m: float, tolerance_m: float) -> int:
    """Facets N around a circle of ``radius_m`` so that the mid-radius N-gon stays within
    ``tolerance_m`` of it: the smallest multiple of 4, at least 8 and at most :data:`MAX_FACETS`,
    with ``r·(π/N)²/4 ≤ tolerance_m``."""
    if not radius_m > 0 or not tolerance_m > 0:
        raise ValueError(f"radius_m and tolerance_m must be > 0 m, got {radius_m!r} and {tolerance_m!r}")
    n = math.pi * math.sqrt(radius_m / (4.0 * tolerance_m))
    return int(min(MAX_FACETS, max(8, 4 * math.ceil(n / 4.0))))


def _vertex_radius(radius_m: float, n: int) -> float:
    return 2.0 * radius_m / (1.0 + math.cos(math.pi / n))


def box(half_extents_m) -> Polyhedron:
    """A box centred on the origin with half extents (hx, hy, hz) in metres."""
    h = np.asarray(half_extents_m, dtype=np.float64)
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=np.float64)
    vertices = signs * h  # index = 4·(x>0) + 2·(y>0) + (z>0)
    loops = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    return _oriented(vertices, loops)


def prism(radius_m: float, length_m: float, n: int) -> Polyhedron:
    """An n-gon prism along z standing for a cylinder of ``radius_m``, ``length_m`` long, centred."""
    angles = 2.0 * math.pi * np.arange(n) / n
    rv = _vertex_radius(radius_m, n)
    ring = np.column_stack((rv * np.cos(angles), rv * np.sin(angles)))
    half = length_m / 2.0
    vertices = np.vstack((np.column_stack((ring, np.full(n, -half))), np.column_stack((ring, np.full(n, half)))))
    loops = [(k, (k + 1) % n, n + (k + 1) % n, n + k) for k in range(n)]
    loops += [tuple(range(n)), tuple(range(n, 2 * n))]
    return _oriented(vertices, loops)


def latlong(radius_m: float, half_length_m: float, n: int) -> Polyhedron:
    """A sphere (``half_length_m`` = 0) or a capsule along z: n meridians, n/2 latitude bands per
    sphere, the two hemispheres ``2·half_length_m`` apart (their equators joined by quads)."""
    rv = _vertex_radius(radius_m, n)
    bands = n // 2
    lon = 2.0 * math.pi * np.arange(n) / n
    rings = []  # (z, ring radius) from the north pole down; the equator doubles for a capsule
    for i in range(1, bands):
        theta = math.pi * i / bands
        shift = half_length_m if theta < math.pi / 2 - 1e-12 else -half_length_m
        if abs(theta - math.pi / 2) < 1e-12:
            rings.append((half_length_m, rv))
            if half_length_m > 0:
                rings.append((-half_length_m, rv))
            continue
        rings.append((rv * math.cos(theta) + shift, rv * math.sin(theta)))
    points = [np.array([0.0, 0.0, rv + half_length_m])]
    for z, r in rings:
        points.extend(np.column_stack((r * np.cos(lon), r * np.sin(lon), np.full(n, z))))
    points.append(np.array([0.0, 0.0, -rv - half_length_m]))
    vertices = np.array(points)
    south = len(vertices) - 1
    first = lambda i: 1 + i * n  # noqa: E731 (index of ring i's first vertex)
    loops = [(0, first(0) + k, first(0) + (k + 1) % n) for k in range(n)]
    for i in range(len(rings) - 1):
        a, b = first(i), first(i + 1)
        loops += [(a + k, b + k, b + (k + 1) % n, a + (k + 1) % n) for k in range(n)]
    last = first(len(rings) - 1)
    loops += [(south, last + (k + 1) % n, last + k) for k in range(n)]
    return _oriented(vertices, loops)


GEOMETRY_NAMES = {
    p.GEOM_BOX: "box",
    p.GEOM_CYLINDER: "cylinder",
    p.GEOM_SPHERE: "sphere",
    p.GEOM_CAPSULE: "capsule",
    p.GEOM_MESH: "mesh",
    p.GEOM_PLANE: "plane",
}


def polyhedron_for(geometry: int, dims, tolerance_m: float) -> Polyhedron:
    """The polyhedron of a pybullet visual shape of type ``geometry`` with ``getVisualShapeData``
    dimensions ``dims`` (box: full sizes; cylinder, capsule: (length, radius); sphere: (radius,)),
    in the shape's frame. Meshes and planes are not supported (ValueError). Built once per shape
    (cached: treat the result as read-only)."""
    return _polyhedron(int(geometry), tuple(float(v) for v in dims), float(tolerance_m))


@lru_cache(maxsize=256)
def _polyhedron(geometry: int, dims: tuple, tolerance_m: float) -> Polyhedron:
    if geometry == p.GEOM_BOX:
        return box(np.asarray(dims[:3], dtype=np.float64) / 2.0)
    if geometry == p.GEOM_CYLINDER:
        length, radius = float(dims[0]), float(dims[1])
        return prism(radius, length, facets_for(radius, tolerance_m))
    if geometry == p.GEOM_SPHERE:
        radius = float(dims[0])
        return latlong(radius, 0.0, facets_for(radius, tolerance_m))
    if geometry == p.GEOM_CAPSULE:
        length, radius = float(dims[0]), float(dims[1])
        return latlong(radius, length / 2.0, facets_for(radius, tolerance_m))
    name = GEOMETRY_NAMES.get(geometry, str(geometry))
    raise ValueError(
        f"the fast renderer draws boxes, cylinders, spheres and capsules, not a {name} visual shape; "
        "use WorldConfig(renderer='pybullet') for this scene"
    )
