"""What the fast renderer knows of a pybullet client: every visual primitive as a convex polyhedron,
grouped by rigid part, and how to ask pybullet where the parts are now.

Frames, as measured against pybullet and its TinyRenderer (``tests/world/test_raster.py``,
``test_link_frames_agree_with_tinyrenderer_for_offset_turned_inertial_frames``): the local visual
frame ``getVisualShapeData`` reports is relative to the link frame (the URDF's link frame, or for
``createMultiBody`` the frame ``basePosition`` places), for the base as for child links.
``getBasePositionAndOrientation`` gives the base's inertial frame, so the base link frame is that
pose times the inverse of ``getDynamicsInfo``'s local inertial frame; ``getLinkStates`` gives
child link frames directly (``worldLinkFrame``, fields 4 and 5).

A *group* is a set of links that move together: the base with every link joined to it by fixed
joints only, and each link behind a moving joint with its own fixed descendants. Primitives are
stored in their group's frame, so that one pose query per group places them all; boxes that tile
a larger box are merged (:mod:`evservo.world.raster.scene.merge`) and shapes nested in another are
carved down to what sticks out (:mod:`evservo.world.raster.scene.carve`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pybullet as p

from ..layout import SceneArrays
from .carve import carve
from .merge import Primitive, box_frame, merge_boxes, plain
from .pack import concat, pack, separable
from .shapes import polyhedron_for


def _matrix(position, quaternion_xyzw) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = np.array(p.getMatrixFromQuaternion(list(quaternion_xyzw))).reshape(3, 3)
    T[:3, 3] = position
    return T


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
        self.arrays = concat(packs)

    def _body(self, body: int, tolerance_m: float, contact_m: float) -> tuple[SceneArrays, tuple] | None:
        """(the body's own SceneArrays, its moving links), from the cache when the body's visual shapes,
        joints and base inertial frame are those of a body read before (None: no visual shapes)."""
        c = self.client
        shapes = p.getVisualShapeData(body, physicsClientId=c)
        if not shapes:
            return None
        count = p.getNumJoints(body, physicsClientId=c)
        joints = tuple(p.getJointInfo(body, j, physicsClientId=c) for j in range(count))
        key = (shapes, joints, p.getDynamicsInfo(body, -1, physicsClientId=c)[3:5], tolerance_m, contact_m)
        if key not in _BODIES:
            if len(_BODIES) >= 64:
                _BODIES.pop(next(iter(_BODIES)))
            offsets: list = []
            prims: list[Primitive] = []
            moving = self._read_body(body, shapes, joints, tolerance_m, offsets, prims)
            prims = carve(merge_boxes(prims), lambda a, b: not separable(a.hull, b.hull, contact_m))
            _BODIES[key] = (pack(offsets, prims, contact_m), moving)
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


_BODIES: dict = {}
"""Packed bodies by what defines them (visual shapes, joints, base inertial frame, tolerances): a
scene read again after a change re-packs only the bodies that changed."""
