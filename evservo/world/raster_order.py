"""Front-to-back order of the primitives in view (numba kernels).

Each primitive is a convex polyhedron, so its own front faces never overlap one another; what
needs an order is the set of pairs of primitives whose images may overlap (bounding boxes).
For disjoint convex bodies a separating plane exists, and along every ray from the camera the
body on the camera's side of that plane comes first. For two primitives of one rigid group the
plane is found once (:mod:`evservo.world.raster_scene`); across groups a face plane of either is
searched here, in the camera frame. The primitives are then taken in a topological order of
those relations, the nearest (smallest depth of any hull vertex) first among the free ones;
pairs with no separating face plane (interpenetrating, or separated only by an edge-edge plane)
follow that depth rule only, and so does a cycle, broken at its nearest member.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def _separated(planes_of, a, b, M, prim_int, face_plane, vc, contact_m):  # pragma: no cover (jitted)
    """Search the face planes of primitive ``planes_of`` (a or b) for one with the other primitive
    outside; returns +1 if b is in front of a, −1 if a is in front of b, 0 if none separates."""
    other = b if planes_of == a else a
    R = M[prim_int[planes_of, 0]]
    v0, nv = prim_int[other, 1], prim_int[other, 5]  # the other's hull vertices
    for f in range(prim_int[planes_of, 3], prim_int[planes_of, 3] + prim_int[planes_of, 4]):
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
def _verdict(i, j, M, prim_int, face_plane, vc, sep, sep_kind, contact_m):  # pragma: no cover (jitted)
    """+1 if primitive j is in front of i, −1 if i is in front of j, 0 if unknown."""
    if sep_kind[i, j] == 1:
        Mg = M[prim_int[i, 0]]
        s = -sep[i, j, 3]  # the camera's signed distance to the plane, in the group frame
        for r in range(3):
            s -= sep[i, j, r] * (Mg[0, r] * Mg[0, 3] + Mg[1, r] * Mg[1, 3] + Mg[2, r] * Mg[2, 3])
        return 1 if s > 0.0 else -1
    if sep_kind[i, j] == 0:
        verdict = _separated(i, i, j, M, prim_int, face_plane, vc, contact_m)
        if verdict == 0:
            verdict = _separated(j, i, j, M, prim_int, face_plane, vc, contact_m)
        return verdict
    return 0


@njit(cache=True)
def front_to_back(vis, key, box, M, prim_int, face_plane, vc, sep, sep_kind, contact_m):  # pragma: no cover (jitted)
    """Indices into ``vis`` (the primitives in view), front to back; ``key``: nearest depth (m),
    ``box``: pixel bounding boxes (u0, u1, v0, v1)."""
    n = len(vis)
    behind = np.zeros((n, n), dtype=np.bool_)  # behind[a, b]: b is behind a (a must come first)
    indeg = np.zeros(n, dtype=np.int64)
    for a in range(n):
        for b in range(a + 1, n):
            if box[a, 0] > box[b, 1] or box[b, 0] > box[a, 1] or box[a, 2] > box[b, 3] or box[b, 2] > box[a, 3]:
                continue
            verdict = _verdict(vis[a], vis[b], M, prim_int, face_plane, vc, sep, sep_kind, contact_m)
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
    return order
