"""Front-to-back order of the primitives in view (numba kernels).

Each primitive is a convex polyhedron, so its own front faces never overlap one another; what
needs an order is the set of pairs of primitives whose images may overlap (bounding boxes).
For disjoint convex bodies a separating plane exists, and along every ray from the camera the
body on the camera's side of that plane comes first. For two primitives of one rigid group the
plane is found once (:mod:`evservo.world.raster.scene.bodies`); across groups a face plane of either is
searched here, in the camera frame. The primitives are then taken in a topological order of
those relations, the nearest (smallest depth of any hull vertex) first among the free ones.
A pair with no separating face plane (the two interpenetrate, like a wheel's hub poking out of
its tyre or the surround passing through the table's slab, or are separated only by an
edge-edge plane) is settled by a ray through a point where both bounding boxes overlap: the
primitive the ray enters first is in front there (exact if their images overlap only where the
ray tells the truth). A cycle is broken at its nearest member.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..layout import (
    BOX_U0,
    BOX_U1,
    BOX_V0,
    BOX_V1,
    PRIM_FACES,
    PRIM_FIRST_FACE,
    PRIM_FIRST_VERTEX,
    PRIM_GROUP,
    PRIM_HULL_VERTICES,
    SEP_ACROSS_GROUPS,
    SEP_PLANE,
)


@njit(cache=True)
def _separated(planes_of, a, b, M, prim_int, face_plane, vc, contact_m):  # pragma: no cover (jitted)
    """Search the face planes of primitive ``planes_of`` (a or b) for one with the other primitive
    outside; returns +1 if b is in front of a, −1 if a is in front of b, 0 if none separates."""
    other = b if planes_of == a else a
    R = M[prim_int[planes_of, PRIM_GROUP]]
    v0, nv = prim_int[other, PRIM_FIRST_VERTEX], prim_int[other, PRIM_HULL_VERTICES]  # the other's hull
    f0 = prim_int[planes_of, PRIM_FIRST_FACE]
    for f in range(f0, f0 + prim_int[planes_of, PRIM_FACES]):
        nx = R[0, 0] * face_plane[f, 0] + R[0, 1] * face_plane[f, 1] + R[0, 2] * face_plane[f, 2]
        ny = R[1, 0] * face_plane[f, 0] + R[1, 1] * face_plane[f, 1] + R[1, 2] * face_plane[f, 2]
        nz = R[2, 0] * face_plane[f, 0] + R[2, 1] * face_plane[f, 1] + R[2, 2] * face_plane[f, 2]
        d = face_plane[f, 3] + nx * R[0, 3] + ny * R[1, 3] + nz * R[2, 3]
        ok = True
        for v in range(v0, v0 + nv):
            if nx * vc[v, 0] + ny * vc[v, 1] + nz * vc[v, 2] - d < -contact_m:
                ok = False
                break
        if ok:  # the camera (the origin) outside this face is on the other's side: the other is in front
            other_in_front = -d > 0.0
            b_in_front = other_in_front if other == b else not other_in_front
            return 1 if b_in_front else -1
    return 0


@njit(cache=True)
def _entry_depth(i, d, M, prim_int, face_plane):  # pragma: no cover (jitted)
    """Where the ray t·d (camera frame, t = depth) enters primitive i; inf if it misses."""
    R = M[prim_int[i, PRIM_GROUP]]
    t_in, t_out = 0.0, np.inf
    f0 = prim_int[i, PRIM_FIRST_FACE]
    for f in range(f0, f0 + prim_int[i, PRIM_FACES]):
        nx = R[0, 0] * face_plane[f, 0] + R[0, 1] * face_plane[f, 1] + R[0, 2] * face_plane[f, 2]
        ny = R[1, 0] * face_plane[f, 0] + R[1, 1] * face_plane[f, 1] + R[1, 2] * face_plane[f, 2]
        nz = R[2, 0] * face_plane[f, 0] + R[2, 1] * face_plane[f, 1] + R[2, 2] * face_plane[f, 2]
        off = face_plane[f, 3] + nx * R[0, 3] + ny * R[1, 3] + nz * R[2, 3]
        nd = nx * d[0] + ny * d[1] + nz * d[2]
        if nd > 0.0:
            t_out = min(t_out, off / nd)
        elif nd < 0.0:
            t_in = max(t_in, off / nd)
        elif off < 0.0:
            return np.inf
    return t_in if t_in <= t_out else np.inf


@njit(cache=True)
def _ray_verdict(i, j, box_i, box_j, camera, M, prim_int, face_plane):  # pragma: no cover (jitted)
    """+1 if j is nearer than i along a ray through the middle of their boxes' overlap, −1 if i is, 0 if
    the ray misses either."""
    u = 0.5 * (max(box_i[BOX_U0], box_j[BOX_U0]) + min(box_i[BOX_U1], box_j[BOX_U1]))
    v = 0.5 * (max(box_i[BOX_V0], box_j[BOX_V0]) + min(box_i[BOX_V1], box_j[BOX_V1]))
    d = np.array([(u - camera.cx) / camera.fx, (v - camera.cy) / camera.fy, 1.0])
    ti, tj = _entry_depth(i, d, M, prim_int, face_plane), _entry_depth(j, d, M, prim_int, face_plane)
    if ti == np.inf or tj == np.inf or ti == tj:
        return 0
    return 1 if tj < ti else -1


@njit(cache=True)
def _verdict(i, j, M, prim_int, face_plane, vc, sep, sep_kind, contact_m):  # pragma: no cover (jitted)
    """+1 if primitive j is in front of i, −1 if i is in front of j, 0 if no face plane separates them."""
    if sep_kind[i, j] == SEP_PLANE:
        Mg = M[prim_int[i, PRIM_GROUP]]
        s = -sep[i, j, 3]  # the camera's signed distance to the plane, in the group frame
        for r in range(3):
            s -= sep[i, j, r] * (Mg[0, r] * Mg[0, 3] + Mg[1, r] * Mg[1, 3] + Mg[2, r] * Mg[2, 3])
        return 1 if s > 0.0 else -1
    if sep_kind[i, j] == SEP_ACROSS_GROUPS:
        verdict = _separated(i, i, j, M, prim_int, face_plane, vc, contact_m)
        if verdict == 0:
            verdict = _separated(j, i, j, M, prim_int, face_plane, vc, contact_m)
        return verdict
    return 0  # SEP_INTERPENETRATING


@njit(cache=True)
def front_to_back(in_view, camera, M, vc, scene, contact_m):  # pragma: no cover (jitted)
    """Indices into ``in_view`` (:class:`~evservo.world.raster.layout.InView`), front to back, and
    ``behind`` (n, n): ``behind[a, b]`` when b was found to lie behind a. ``M`` (G, 3, 4): each group
    frame in the camera frame; ``vc``: the hulls' vertices in the camera frame (m); primitives
    overlapping by less than ``contact_m`` (m) touch."""
    vis, key, box = in_view.prim, in_view.depth_m, in_view.box
    prim_int, face_plane, sep, sep_kind = scene.prim_int, scene.face_plane, scene.sep, scene.sep_kind
    n = len(vis)
    behind = np.zeros((n, n), dtype=np.bool_)  # behind[a, b]: b is behind a (a must come first)
    indeg = np.zeros(n, dtype=np.int64)
    for a in range(n):
        for b in range(a + 1, n):
            if box[a, BOX_U0] > box[b, BOX_U1] or box[b, BOX_U0] > box[a, BOX_U1]:
                continue
            if box[a, BOX_V0] > box[b, BOX_V1] or box[b, BOX_V0] > box[a, BOX_V1]:
                continue
            verdict = _verdict(vis[a], vis[b], M, prim_int, face_plane, vc, sep, sep_kind, contact_m)
            if verdict == 0:
                verdict = _ray_verdict(vis[a], vis[b], box[a], box[b], camera, M, prim_int, face_plane)
            if verdict == 1:
                behind[b, a] = True
                indeg[a] += 1
            elif verdict == -1:
                behind[a, b] = True
                indeg[b] += 1
    order = np.empty(n, dtype=np.int64)
    done = np.zeros(n, dtype=np.bool_)
    for step in range(n):
        best, best_free = -1, False
        for a in range(n):
            if done[a]:
                continue
            free = indeg[a] == 0
            if best < 0 or (free and not best_free) or (free == best_free and key[a] < key[best]):
                best, best_free = a, free
        done[best] = True
        order[step] = best
        for b in range(n):
            if behind[best, b]:
                indeg[b] -= 1
    return order, behind
