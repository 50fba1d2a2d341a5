"""Interpenetrating primitives of one rigid group, carved into pieces that do not interpenetrate.

Painter's order needs primitives that a plane separates. A URDF may nest one shape in another
with a little sticking out: the mobile robot's wheel hubs are 1 mm longer than their tyres, its
caster sphere dips 1 mm into the chassis. No order of two such shapes is right for every pixel
(the hub's cap is in front of the tyre, its hidden sides are not), so the smaller shape is replaced
by the convex pieces of it outside the larger: for the larger one's faces f₁, f₂, … the piece k is
the smaller shape cut to the outer side of fₖ and the inner sides of f₁ … fₖ₋₁ (disjoint pieces
whose union is the part outside). A hub becomes two 0.5 mm discs on either side of its tyre,
each separated from the tyre by the tyre's cap plane.
"""

from __future__ import annotations

import numpy as np

from .merge import Primitive, plain
from .shapes import Polyhedron, _oriented, newell

MIN_VOLUME_M3 = 1e-12
"""A piece smaller than this (a 0.1 mm cube) is dropped."""


def volume(poly: Polyhedron) -> float:
    """Volume (m³) of a convex polyhedron: Σ over faces of (area · offset) / 3."""
    total = 0.0
    for loop, _normal, d in zip(poly.faces, poly.normals, poly.offsets):
        area = 0.5 * np.linalg.norm(newell(poly.vertices[list(loop)]))
        total += area * d
    return total / 3.0


def clip(poly: Polyhedron, normal: np.ndarray, offset: float) -> Polyhedron | None:
    """The part of ``poly`` with ``normal · x <= offset``; None when less than :data:`MIN_VOLUME_M3` is left."""
    side = poly.vertices @ normal - offset
    side[np.abs(side) <= 1e-12] = 0.0
    if np.all(side <= 0.0):
        return poly
    if np.all(side >= 0.0):
        return None
    points: list = []
    index: dict = {}

    def add(v) -> int:
        key = tuple(np.round(v, 12))
        if key not in index:
            index[key] = len(points)
            points.append(np.asarray(v, dtype=np.float64))
        return index[key]

    loops, cut = [], []
    for loop in poly.faces:
        out = []
        for a, b in zip(loop, loop[1:] + loop[:1]):
            sa, sb = side[a], side[b]
            if sa <= 0.0:
                out.append(add(poly.vertices[a]))
            if (sa < 0.0 < sb) or (sb < 0.0 < sa):
                k = add(poly.vertices[a] + sa / (sa - sb) * (poly.vertices[b] - poly.vertices[a]))
                out.append(k)
                cut.append(k)
        out = [v for i, v in enumerate(out) if v != out[i - 1]]
        if len(out) >= 3:
            loops.append(tuple(out))
    cut += [index[tuple(np.round(poly.vertices[v], 12))] for v in range(len(side)) if side[v] == 0.0]
    cut = sorted(set(cut))
    if len(cut) >= 3:  # the cap on the cutting plane, its points in angular order
        pts = np.array([points[k] for k in cut])
        centre = pts.mean(axis=0)
        u = pts[0] - centre
        u /= np.linalg.norm(u)
        w = np.cross(normal, u)
        angles = np.arctan2((pts - centre) @ w, (pts - centre) @ u)
        loops.append(tuple(cut[k] for k in np.argsort(angles)))
    piece = _oriented(np.array(points), loops)
    return piece if volume(piece) > MIN_VOLUME_M3 else None


_PIECES: dict = {}
"""Carved pieces by the two shapes' vertices and planes: the same URDF carves the same way each time."""


def outside(small: Polyhedron, big: Polyhedron) -> list[Polyhedron]:
    """Disjoint convex pieces of ``small`` that lie outside ``big`` (remembered for the last 64 pairs)."""
    key = (small.vertices.tobytes(), big.vertices.tobytes(), big.normals.tobytes(), big.offsets.tobytes())
    if key not in _PIECES:
        if len(_PIECES) >= 64:
            _PIECES.pop(next(iter(_PIECES)))
        _PIECES[key] = _outside(small, big)
    return _PIECES[key]


def _outside(small: Polyhedron, big: Polyhedron) -> list[Polyhedron]:
    pieces, rest = [], small
    for n, d in zip(big.normals, big.offsets):
        beyond = clip(rest, -n, -d)  # the part of what is left on the outer side of this face
        if beyond is not None:
            pieces.append(beyond)
        rest = clip(rest, n, d)
        if rest is None:
            break
    return pieces


def carve(prims: list[Primitive], interpenetrating) -> list[Primitive]:
    """Replace the smaller of each pair ``interpenetrating(a, b)`` says overlap by its pieces outside the
    larger (plain primitives of one colour only; others are kept as they are)."""
    out = list(prims)
    for i in range(len(out)):
        for j in range(len(out)):
            a, b = out[i], out[j]
            if a is None or b is None or i == j or a.group != b.group or not interpenetrating(a, b):
                continue
            small, big = (i, j) if volume(a.hull) <= volume(b.hull) else (j, i)
            colours = {tuple(rgb) for parts in out[small].parts for _, rgb in parts}
            if len(colours) != 1:
                continue
            rgb = np.array(next(iter(colours)))
            pieces = [plain(out[small].group, piece, rgb) for piece in outside(out[small].hull, out[big].hull)]
            out[small] = None
            out.extend(pieces)
    return [p for p in out if p is not None]
