"""What the fast renderer knows of a pybullet client: every visual primitive as a convex polyhedron,
grouped by rigid part, and how to ask pybullet where the parts are now.

Frames, as measured against pybullet and its TinyRenderer (tests/test_raster.py): the local
visual frame ``getVisualShapeData`` reports is relative to the link frame (the URDF's link
frame, or for ``createMultiBody`` the frame ``basePosition`` places), for the base as for child
links. ``getBasePositionAndOrientation`` gives the base's inertial frame, so the base link frame
is that pose times the inverse of ``getDynamicsInfo``'s local inertial frame; ``getLinkStates``
gives child link frames directly (``worldLinkFrame``, fields 4 and 5).

A *group* is a set of links that move together: the base with every link joined to it by fixed
joints only, and each link behind a moving joint with its own fixed descendants. Primitives are
stored in their group's frame, so that one pose query per group places them all; boxes that tile
a larger box are merged (:mod:`evservo.world.raster_merge`) and shapes nested in another are
carved down to what sticks out (:mod:`evservo.world.raster_carve`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pybullet as p

from .raster_carve import carve
from .raster_edges import face_segments
from .raster_merge import Primitive, box_frame, merge_boxes, plain
from .raster_shapes import polyhedron_for


def _matrix(position, quaternion_xyzw) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = np.array(p.getMatrixFromQuaternion(list(quaternion_xyzw))).reshape(3, 3)
    T[:3, 3] = position
    return T


@dataclass(frozen=True)
class SceneArrays:
    """The scene packed for the kernels (all in group frames, metres).

    ``group_offset`` (G, 4, 4): the group frame in the frame pybullet reports for it (the base's
    inertial frame or the link frame). ``prim_int`` (P, 7): group, first vertex, vertex count,
    first face, face count, hull vertex count (the hull's vertices come first; the rest are the
    parts'), and the part whose colour the whole primitive has (−1: several colours).
    ``prim_sphere`` (P, 4): bounding sphere centre and radius. ``vertices`` (V, 3).
    ``face_plane`` (F, 4): outward normal and offset. ``face_loop`` (F, 2): first index into
    ``loops`` and count of the hull face; ``face_parts`` (F, 2): first part and count.
    ``part_loop`` (Q, 2): first index into ``loops`` and count; ``part_rgb`` (Q, 3): its colour 0..1.
    ``loops`` (L,): vertex indices, counter-clockwise from outside. ``face_segs`` (F, 2): first segment
    and count of a face of several parts (0 for one part): ``seg_ends`` (S, 2) vertex indices,
    ``seg_cover`` (S,) and ``seg_rgb`` (S, 3) their weights (:mod:`evservo.world.raster_edges`).
    ``sep`` (P, P, 4): for primitives i, j of one
    group, a plane (n, d) with i inside (n·x ≤ d) and j outside, where ``sep_kind`` is 1; kind 2:
    the pair has no separating face plane (they interpenetrate); kind 0: different groups.
    """

    group_offset: np.ndarray
    prim_int: np.ndarray
    prim_sphere: np.ndarray
    vertices: np.ndarray
    face_plane: np.ndarray
    face_loop: np.ndarray
    face_parts: np.ndarray
    part_loop: np.ndarray
    part_rgb: np.ndarray
    loops: np.ndarray
    face_segs: np.ndarray
    seg_ends: np.ndarray
    seg_cover: np.ndarray
    seg_rgb: np.ndarray
    sep: np.ndarray
    sep_kind: np.ndarray
    max_loop: int


@dataclass(frozen=True)
class _BodyQuery:
    body: int
    moving_links: tuple  # link indices queried with getLinkStates, one group each after the base group


class SceneDescription:
    """The visual primitives of every body in pybullet ``client``, read once (see :meth:`is_current`).

    ``tolerance_m``: facet tolerance for curved shapes; ``contact_m``: primitives overlapping by
    less than this count as touching when their order is settled (both metres).
    """

    def __init__(self, client: int, tolerance_m: float, contact_m: float) -> None:
        self.client = client
        self.body_ids = self.current_ids(client)
        self._queries: list[_BodyQuery] = []
        packs = []
        for body in self.body_ids:
            pack = self._body(body, tolerance_m, contact_m)
            if pack is not None:
                self._queries.append(_BodyQuery(body, pack[1]))
                packs.append(pack[0])
        self.arrays = _concat(packs)

    def _body(self, body: int, tolerance_m: float, contact_m: float):
        """(the body's own SceneArrays, its moving links), from the cache when the body's visual shapes,
        joints and base inertial frame are those of a body read before (None: no visual shapes)."""
        c = self.client
        shapes = p.getVisualShapeData(body, physicsClientId=c)
        if not shapes:
            return None
        joints = tuple(
            p.getJointInfo(body, j, physicsClientId=c) for j in range(p.getNumJoints(body, physicsClientId=c))
        )
        key = (shapes, joints, p.getDynamicsInfo(body, -1, physicsClientId=c)[3:5], tolerance_m, contact_m)
        if key not in _BODIES:
            if len(_BODIES) >= 64:
                _BODIES.pop(next(iter(_BODIES)))
            offsets: list = []
            prims: list[Primitive] = []
            moving = self._read_body(body, shapes, joints, tolerance_m, offsets, prims)
            prims = carve(merge_boxes(prims), lambda a, b: not _separable(a.hull, b.hull, contact_m))
            _BODIES[key] = (_pack(offsets, prims, contact_m), moving)
        return _BODIES[key]

    @staticmethod
    def current_ids(client: int) -> tuple:
        """The body ids in ``client`` now, in pybullet's order."""
        count = p.getNumBodies(physicsClientId=client)
        return tuple(p.getBodyUniqueId(i, physicsClientId=client) for i in range(count))

    def is_current(self) -> bool:
        """False when bodies were added or removed since this description was read. (A body removed
        and another created in its place under the same id is not noticed: call refresh.)"""
        return self.current_ids(self.client) == self.body_ids

    def _read_body(self, body: int, shapes, joints, tolerance_m: float, offsets: list, prims: list) -> tuple:
        """Append the body's group offsets and primitives (group indices from 0); returns its moving links."""
        c = self.client
        group_of, link_pose = {-1: -1}, {}
        com_pos, com_orn = p.getBasePositionAndOrientation(body, physicsClientId=c)
        inertial = p.getDynamicsInfo(body, -1, physicsClientId=c)[3:5]
        base_offset = np.linalg.inv(_matrix(*inertial))  # base link frame in the inertial frame
        link_pose[-1] = _matrix(com_pos, com_orn) @ base_offset
        for j, info in enumerate(joints):
            group_of[j] = group_of[info[16]] if info[2] == p.JOINT_FIXED else j
            state = p.getLinkState(body, j, computeForwardKinematics=True, physicsClientId=c)
            link_pose[j] = _matrix(state[4], state[5])
        moving = tuple(sorted({g for g in group_of.values() if g != -1}))
        first = len(offsets)
        index = {-1: first, **{link: first + 1 + k for k, link in enumerate(moving)}}
        offsets.append(base_offset)
        offsets.extend(np.eye(4) for _ in moving)
        for shape in shapes:
            link, geometry, dims = shape[1], shape[2], shape[3]
            local_pos, local_orn, rgba = shape[5], shape[6], shape[7]
            group = group_of[link]
            T_group_shape = np.linalg.inv(link_pose[group]) @ link_pose[link] @ _matrix(local_pos, local_orn)
            try:
                poly = polyhedron_for(geometry, dims, tolerance_m)
            except ValueError as exc:
                raise ValueError(f"body {body} link {link}: {exc}") from None
            frame = box_frame(T_group_shape, np.asarray(dims[:3]) / 2.0) if geometry == p.GEOM_BOX else None
            prims.append(
                plain(index[group], poly.transformed(T_group_shape), np.asarray(rgba[:3], dtype=np.float64), frame)
            )
        return moving

    def poses(self) -> np.ndarray:
        """(G, 7): per group, pybullet's world position (m) and quaternion (x, y, z, w) now."""
        c, flat = self.client, []
        for q in self._queries:
            pos, orn = p.getBasePositionAndOrientation(q.body, physicsClientId=c)
            flat += pos
            flat += orn
            if q.moving_links:
                for state in p.getLinkStates(q.body, q.moving_links, computeForwardKinematics=True, physicsClientId=c):
                    flat += state[4]
                    flat += state[5]
        return np.array(flat, dtype=np.float64).reshape(-1, 7)


def _pack(offsets: list, prims: list[Primitive], contact_m: float) -> SceneArrays:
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
        prim_int.append(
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
        max([n for _, n in part_loop + face_loop] + [int(n) for n in prim_int[:, 5]] + [3]),
    )


_BODIES: dict = {}
"""Packed bodies by what defines them (visual shapes, joints, base inertial frame, tolerances): a
scene read again after a change re-packs only the bodies that changed."""


def _concat(packs: list[SceneArrays]) -> SceneArrays:
    """The bodies' arrays as one scene: every index shifted past the bodies before it."""
    if not packs:
        return _pack([], [], 0.0)
    offs = {
        name: np.cumsum([0] + [len(getattr(k, name)) for k in packs[:-1]])
        for name in ("group_offset", "vertices", "face_plane", "part_rgb", "loops", "seg_ends", "prim_int")
    }
    shift = lambda name, field: [getattr(k, field) + offs[name][b] for b, k in enumerate(packs)]  # noqa: E731
    prim_int = []
    for b, k in enumerate(packs):
        block = k.prim_int.copy()
        block[:, 0] += offs["group_offset"][b]
        block[:, 1] += offs["vertices"][b]
        block[:, 3] += offs["face_plane"][b]
        block[:, 6] = np.where(block[:, 6] >= 0, block[:, 6] + offs["part_rgb"][b], -1)
        prim_int.append(block)
    starts = lambda field, name: [
        np.column_stack((getattr(k, field)[:, 0] + offs[name][b], getattr(k, field)[:, 1]))  # noqa: E731
        for b, k in enumerate(packs)
    ]
    P = sum(len(k.prim_int) for k in packs)
    sep, kind = np.zeros((P, P, 4)), np.zeros((P, P), dtype=np.int8)
    for b, k in enumerate(packs):
        s = slice(offs["prim_int"][b], offs["prim_int"][b] + len(k.prim_int))
        sep[s, s], kind[s, s] = k.sep, k.sep_kind
    cat = lambda parts, dtype=None: np.concatenate(parts).astype(dtype) if dtype else np.concatenate(parts)  # noqa: E731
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


def _separable(a, b, contact_m: float) -> bool:
    """True when a face plane of convex polyhedron a or b has the other outside it (to ``contact_m``)."""
    for one, other in ((a, b), (b, a)):
        gaps = other.vertices @ one.normals.T - one.offsets  # (V_other, F_one)
        if np.any(gaps.min(axis=0) >= -contact_m):
            return True
    return False


def _separating_planes(prim_int: np.ndarray, vertices: np.ndarray, face_plane: np.ndarray, contact_m: float):
    """For each pair of primitives in one group, the face plane (of either) that separates them best."""
    P = len(prim_int)
    sep, kind = np.zeros((P, P, 4)), np.zeros((P, P), dtype=np.int8)
    for group in np.unique(prim_int[:, 0]) if P else ():
        members = np.flatnonzero(prim_int[:, 0] == group)
        if len(members) < 2:
            continue
        v_idx = np.concatenate([np.arange(prim_int[i, 1], prim_int[i, 1] + prim_int[i, 5]) for i in members])
        f_idx = np.concatenate([np.arange(prim_int[i, 3], prim_int[i, 3] + prim_int[i, 4]) for i in members])
        gaps = vertices[v_idx] @ face_plane[f_idx, :3].T - face_plane[f_idx, 3]  # (Vg, Fg) signed distances
        v_starts = np.concatenate(([0], np.cumsum(prim_int[members, 5])[:-1]))
        clearance = np.minimum.reduceat(gaps, v_starts, axis=0)  # (Pg, Fg): nearest vertex of each member
        f_starts = np.concatenate(([0], np.cumsum(prim_int[members, 4])))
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
                    kind[i, j] = 2
                    continue
                kind[i, j] = 1
                sep[i, j] = face_plane[f_idx[which[b, a]]] if mine >= theirs else -face_plane[f_idx[which[a, b]]]
    return sep, kind
