"""Primitives of the fast renderer, and the merging of boxes that tile a larger box.

A :class:`Primitive` is a convex hull (in its group's frame, metres) whose faces carry coloured
*parts*: convex polygons on the face that together cover it. A plain shape has one part per
face, the face itself in the shape's colour. Boxes of one rigid group that share an orientation
and a slab (the same extent along one of their axes), touch one another and exactly fill their
common bounding box (no overlap, no gap: the sum of their volumes is the box's) merge into one
primitive: the bounding box, its faces carrying the member boxes' faces that lie on them (the
faces inside the union are dropped; their corners snapped to a 1e-9 m grid along the box axes, so
that the corners neighbours share are the same numbers). The textured top's 49 boxes become one 0.18 × 0.12 × 0.01 m
slab whose top face has 49 parts: one convex body to order and cull, one pass to composite.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .shapes import Polyhedron, box

_SAME_M = 1e-9
"""Two coordinates (m) or rotation entries this close are the same (the URDFs round to 1e-9)."""


@dataclass(frozen=True)
class Primitive:
    """``hull``: the convex polyhedron (group frame). ``parts``: one tuple per hull face of
    ``(vertices (k, 3) group frame, rgb (3,) 0..1)`` polygons covering that face.
    ``box``: for a box, ``(R (3, 3), lo (3,), hi (3,))``: its axes in the group frame and its
    extent along them (m); None for other shapes."""

    group: int
    hull: Polyhedron
    parts: tuple
    box: tuple | None = None


def plain(group: int, hull: Polyhedron, rgb: np.ndarray, box_frame: tuple | None = None) -> Primitive:
    """A primitive of one colour: each face is its own single part."""
    parts = tuple(((hull.vertices[list(loop)], rgb),) for loop in hull.faces)
    return Primitive(group, hull, parts, box_frame)


def box_frame(T_group_shape: np.ndarray, half_extents: np.ndarray) -> tuple:
    """``(R, lo, hi)`` of a box of ``half_extents`` (m) placed by ``T_group_shape`` (4 × 4)."""
    R = T_group_shape[:3, :3]
    centre = R.T @ T_group_shape[:3, 3]
    return R, centre - half_extents, centre + half_extents


def merge_boxes(prims: list[Primitive]) -> list[Primitive]:
    """``prims`` with every set of boxes that tiles a larger box replaced by one merged primitive."""
    out, used = [], set()
    for axis in (2, 1, 0):
        for members in _tilings(prims, axis, used):
            used.update(members)
            out.append(_merged([prims[i] for i in members]))
    return [p for i, p in enumerate(prims) if i not in used] + out


def _tilings(prims: list[Primitive], axis: int, used: set) -> list[list[int]]:
    """Index sets of boxes (≥ 2, same group, orientation and slab along ``axis``) that tile their bounding box."""
    classes: dict = {}
    for i, prim in enumerate(prims):
        if prim.box is None or i in used:
            continue
        R, lo, hi = prim.box
        key = (
            prim.group,
            tuple(np.round(R.ravel() / _SAME_M).astype(np.int64)),
            round(lo[axis] / _SAME_M),
            round(hi[axis] / _SAME_M),
        )
        classes.setdefault(key, []).append(i)
    found = []
    for members in classes.values():
        for component in _touching_components(prims, members):
            if len(component) >= 2 and _tiles_its_bounds(prims, component):
                found.append(component)
    return found


def _touching_components(prims: list[Primitive], members: list[int]) -> list[list[int]]:
    lo = np.array([prims[i].box[1] for i in members])
    hi = np.array([prims[i].box[2] for i in members])
    touch = np.all((lo[:, None, :] <= hi[None, :, :] + _SAME_M) & (lo[None, :, :] <= hi[:, None, :] + _SAME_M), axis=2)
    label = list(range(len(members)))
    for a in range(len(members)):
        for b in np.flatnonzero(touch[a]):
            la, lb = label[a], label[b]
            if la != lb:
                label = [la if x == lb else x for x in label]
    groups: dict = {}
    for k, lab in enumerate(label):
        groups.setdefault(lab, []).append(members[k])
    return list(groups.values())


def _tiles_its_bounds(prims: list[Primitive], component: list[int]) -> bool:
    lo = np.array([prims[i].box[1] for i in component])
    hi = np.array([prims[i].box[2] for i in component])
    size = hi.max(axis=0) - lo.min(axis=0)
    volume = float(np.prod(hi - lo, axis=1).sum())
    if abs(volume - float(np.prod(size))) > 1e-9 * float(np.prod(size)):
        return False
    overlap = np.clip(np.minimum(hi[:, None], hi[None]) - np.maximum(lo[:, None], lo[None]), 0.0, None).prod(axis=2)
    np.fill_diagonal(overlap, 0.0)
    return float(overlap.sum()) <= 1e-9 * float(np.prod(size))


def _merged(members: list[Primitive]) -> Primitive:
    R = members[0].box[0]
    lo = np.min([m.box[1] for m in members], axis=0)
    hi = np.max([m.box[2] for m in members], axis=0)
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, R @ ((lo + hi) / 2)
    hull = box((hi - lo) / 2).transformed(T)
    snap = lambda x: (np.round(x @ R / _SAME_M) * _SAME_M) @ R.T  # noqa: E731 (on a 1e-9 m grid along the box axes)
    parts = []
    for normal, offset in zip(hull.normals, hull.offsets):
        on_face = []
        for m in members:
            for f, loop in enumerate(m.hull.faces):
                if m.hull.normals[f] @ normal > 1 - 1e-9 and abs(m.hull.offsets[f] - offset) < _SAME_M:
                    on_face.append((snap(m.hull.vertices[list(loop)]), m.parts[f][0][1]))
        parts.append(tuple(on_face))
    return Primitive(members[0].group, hull, tuple(parts), (R, lo, hi))
