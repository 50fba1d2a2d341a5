"""The scene as the flat :class:`~evservo.world.raster.layout.SceneArrays` the kernels read, and the
planes that settle the order within a group.

Every array is indexed from 0 for one body; :func:`concat` joins bodies, shifting each index past
the bodies before it. All coordinates are in group frames (:mod:`evservo.world.raster.scene.bodies`), metres.
"""

from __future__ import annotations

import numpy as np

from ..layout import (
    COUNT,
    FIRST,
    PRIM_FACES,
    PRIM_FIRST_FACE,
    PRIM_FIRST_VERTEX,
    PRIM_GROUP,
    PRIM_HULL_VERTICES,
    PRIM_UNIFORM_PART,
    SEP_INTERPENETRATING,
    SEP_PLANE,
    SceneArrays,
)
from .edges import face_segments
from .merge import Primitive


def pack(offsets: list, prims: list[Primitive], contact_m: float) -> SceneArrays:
    """One body's (or any set's) group ``offsets`` (4 × 4 each) and primitives as arrays; pairs within a
    group get their separating planes (primitives overlapping by less than ``contact_m`` touch)."""
    prim_int, spheres, verts, planes, face_loop, face_parts, part_loop, part_rgb, loops = ([] for _ in range(9))
    face_segs, seg_ends, seg_cover, seg_rgb = [], [], [], []
    for prim in prims:
        hull, v0, f0 = prim.hull, sum(len(v) for v in verts), len(planes)
        index = {tuple(v): i for i, v in enumerate(hull.vertices)}
        local = list(hull.vertices)
        for loop, parts in zip(hull.faces, prim.parts):
            face_loop.append((len(loops), len(loop)))
            loops.extend(v0 + i for i in loop)
            face_parts.append((len(part_loop), len(parts)))
            part_ids = []
            for polygon, rgb in parts:
                ids = []
                for v in polygon:
                    if tuple(v) not in index:
                        index[tuple(v)] = len(local)
                        local.append(v)
                    ids.append(index[tuple(v)])
                part_loop.append((len(loops), len(ids)))
                loops.extend(v0 + i for i in ids)
                part_rgb.append(rgb)
                part_ids.append(ids)
            face_segs.append((len(seg_ends), 0))
            if len(parts) > 1:
                ends, cover, colour = face_segments(part_ids, [rgb for _, rgb in parts], np.array(local))
                face_segs[-1] = (len(seg_ends), len(ends))
                seg_ends.extend((v0 + a, v0 + b) for a, b in ends)
                seg_cover.extend(cover)
                seg_rgb.extend(colour)
        planes.extend(np.column_stack((hull.normals, hull.offsets)))
        verts.append(np.array(local))
        colours = [rgb for parts in prim.parts for _, rgb in parts]
        one = all(np.array_equal(c, colours[0]) for c in colours)
        first_part = len(part_rgb) - len(colours)
        prim_int.append(  # the columns PRIM_GROUP … PRIM_UNIFORM_PART
            (prim.group, v0, len(local), f0, len(hull.faces), len(hull.vertices), first_part if one else -1)
        )
        centre = hull.vertices.mean(axis=0)
        spheres.append((*centre, np.linalg.norm(hull.vertices - centre, axis=1).max()))
    P = len(prims)
    prim_int = np.array(prim_int, dtype=np.int64).reshape(P, 7)
    vertices = np.vstack(verts) if verts else np.zeros((0, 3))
    face_plane = np.array(planes).reshape(-1, 4)
    sep, kind = _separating_planes(prim_int, vertices, face_plane, contact_m)
    ints = lambda rows: np.array(rows, dtype=np.int64).reshape(-1, 2)  # noqa: E731
    return SceneArrays(
        np.array(offsets).reshape(-1, 4, 4),
        prim_int,
        np.array(spheres).reshape(P, 4),
        vertices,
        face_plane,
        ints(face_loop),
        ints(face_parts),
        ints(part_loop),
        np.array(part_rgb).reshape(-1, 3),
        np.array(loops, dtype=np.int64),
        ints(face_segs),
        ints(seg_ends),
        np.array(seg_cover, dtype=np.float64),
        np.array(seg_rgb).reshape(-1, 3),
        sep,
        kind,
        max([n for _, n in part_loop + face_loop] + [int(n) for n in prim_int[:, PRIM_HULL_VERTICES]] + [3]),
    )


def concat(packs: list[SceneArrays]) -> SceneArrays:
    """The bodies' arrays as one scene: every index shifted past the bodies before it."""
    if not packs:
        return pack([], [], 0.0)
    offs = {
        name: np.cumsum([0] + [len(getattr(k, name)) for k in packs[:-1]])
        for name in ("group_offset", "vertices", "face_plane", "part_rgb", "loops", "seg_ends", "prim_int")
    }
    shift = lambda name, field: [getattr(k, field) + offs[name][b] for b, k in enumerate(packs)]  # noqa: E731
    prim_int = []
    for b, k in enumerate(packs):
        block = k.prim_int.copy()
        block[:, PRIM_GROUP] += offs["group_offset"][b]
        block[:, PRIM_FIRST_VERTEX] += offs["vertices"][b]
        block[:, PRIM_FIRST_FACE] += offs["face_plane"][b]
        uniform = block[:, PRIM_UNIFORM_PART]
        block[:, PRIM_UNIFORM_PART] = np.where(uniform >= 0, uniform + offs["part_rgb"][b], -1)
        prim_int.append(block)

    def starts(field: str, name: str) -> list:  # (start, count) rows: shift the starts
        return [
            np.column_stack((getattr(k, field)[:, FIRST] + offs[name][b], getattr(k, field)[:, COUNT]))
            for b, k in enumerate(packs)
        ]

    P = sum(len(k.prim_int) for k in packs)
    sep, kind = np.zeros((P, P, 4)), np.zeros((P, P), dtype=np.int8)  # SEP_ACROSS_GROUPS off the blocks
    for b, k in enumerate(packs):
        s = slice(offs["prim_int"][b], offs["prim_int"][b] + len(k.prim_int))
        sep[s, s], kind[s, s] = k.sep, k.sep_kind

    def cat(parts: list, dtype=None) -> np.ndarray:
        return np.concatenate(parts).astype(dtype) if dtype else np.concatenate(parts)

    return SceneArrays(
        cat([k.group_offset for k in packs]),
        cat(prim_int),
        cat([k.prim_sphere for k in packs]),
        cat([k.vertices for k in packs]),
        cat([k.face_plane for k in packs]),
        cat(starts("face_loop", "loops")),
        cat(starts("face_parts", "part_rgb")),
        cat(starts("part_loop", "loops")),
        cat([k.part_rgb for k in packs]),
        cat(shift("vertices", "loops"), np.int64),
        cat(starts("face_segs", "seg_ends")),
        cat(shift("vertices", "seg_ends"), np.int64),
        cat([k.seg_cover for k in packs]),
        cat([k.seg_rgb for k in packs]),
        sep,
        kind,
        max(k.max_loop for k in packs),
    )


def separable(a, b, contact_m: float) -> bool:
    """True when a face plane of convex polyhedron a or b has the other outside it (to ``contact_m``)."""
    for one, other in ((a, b), (b, a)):
        gaps = other.vertices @ one.normals.T - one.offsets  # (V_other, F_one)
        if np.any(gaps.min(axis=0) >= -contact_m):
            return True
    return False


def _separating_planes(prim_int: np.ndarray, vertices: np.ndarray, face_plane: np.ndarray, contact_m: float) -> tuple:
    """For each pair of primitives in one group, the face plane (of either) that separates them best."""
    P = len(prim_int)
    sep, kind = np.zeros((P, P, 4)), np.zeros((P, P), dtype=np.int8)  # SEP_ACROSS_GROUPS but where set
    for group in np.unique(prim_int[:, PRIM_GROUP]) if P else ():
        members = np.flatnonzero(prim_int[:, PRIM_GROUP] == group)
        if len(members) < 2:
            continue
        first_v, n_hull = prim_int[:, PRIM_FIRST_VERTEX], prim_int[:, PRIM_HULL_VERTICES]
        first_f, n_faces = prim_int[:, PRIM_FIRST_FACE], prim_int[:, PRIM_FACES]
        v_idx = np.concatenate([np.arange(first_v[i], first_v[i] + n_hull[i]) for i in members])  # hulls' vertices
        f_idx = np.concatenate([np.arange(first_f[i], first_f[i] + n_faces[i]) for i in members])  # their faces
        gaps = vertices[v_idx] @ face_plane[f_idx, :3].T - face_plane[f_idx, 3]  # (Vg, Fg) signed distances
        v_starts = np.concatenate(([0], np.cumsum(prim_int[members, PRIM_HULL_VERTICES])[:-1]))
        clearance = np.minimum.reduceat(gaps, v_starts, axis=0)  # (Pg, Fg): nearest vertex of each member
        f_starts = np.concatenate(([0], np.cumsum(prim_int[members, PRIM_FACES])))
        # best[b, a]: the largest clearance of member b outside a face of member a, and which face
        best = np.empty((len(members), len(members)))
        which = np.empty((len(members), len(members)), dtype=np.int64)
        for a in range(len(members)):
            block = clearance[:, f_starts[a] : f_starts[a + 1]]
            which[:, a] = f_starts[a] + np.argmax(block, axis=1)
            best[:, a] = block[np.arange(len(members)), which[:, a] - f_starts[a]]
        for a, i in enumerate(members):
            for b, j in enumerate(members):
                if i == j:
                    continue
                mine, theirs = best[b, a], best[a, b]  # j outside a face of i; i outside a face of j
                if max(mine, theirs) < -contact_m:
                    kind[i, j] = SEP_INTERPENETRATING
                    continue
                kind[i, j] = SEP_PLANE
                sep[i, j] = face_plane[f_idx[which[b, a]]] if mine >= theirs else -face_plane[f_idx[which[a, b]]]
    return sep, kind
