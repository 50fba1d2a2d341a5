"""One frame of the fast renderer (numba): pose the primitives, cull them, order them front to
back (:mod:`evservo.world.raster.kernels.order`) and composite them with exact area coverage
(:mod:`evservo.world.raster.kernels.coverage`, :mod:`evservo.world.raster.kernels.parts`).

Camera frame as OpenCV (z forward, x right, y down); ``T_camera_world`` maps world to camera.
Pixel (k, r) is the unit square centred on ``u = fx·X/Z + cx = k``, ``v = fy·Y/Z + cy = r``.

A primitive of one colour wholly in front of the near plane is drawn as its outline
(:mod:`evservo.world.raster.kernels.outline`); one whose outline covers the whole image ends the frame:
everything after it in the order is behind it (or was not related to it by any separating plane
or ray, and is then taken to be), so its colour becomes the background (the table top, seen
from above). Other primitives are drawn face by face (back faces culled, faces clipped
to the near plane), a face of several parts in one pass.

The arguments are the named tuples of :mod:`evservo.world.raster.layout`: the scene
(:class:`~evservo.world.raster.layout.SceneArrays`, group frames), its colours
(:class:`~evservo.world.raster.layout.Paint`), the camera
(:class:`~evservo.world.raster.layout.Intrinsics`) and the work arrays
(:class:`~evservo.world.raster.layout.WorkBuffers`). Python hands them to :func:`render_frame`
field by field (``*scene, *paint, *camera, *work``) and it names them again
(``SceneArrays(*fields[:SCENE_END])``, free in compiled code): numba's dispatcher types an array
argument in C and a named tuple in Python (about 1 µs a field per call; a plain tuple of arrays
took twice as long as separate arrays, measured here).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..layout import (
    BOX_U0,
    BOX_U1,
    BOX_V0,
    BOX_V1,
    COUNT,
    FIRST,
    PRIM_FACES,
    PRIM_FIRST_FACE,
    PRIM_FIRST_VERTEX,
    PRIM_GROUP,
    PRIM_HULL_VERTICES,
    PRIM_UNIFORM_PART,
    PRIM_VERTICES,
    Intrinsics,
    InView,
    Paint,
    SceneArrays,
    WorkBuffers,
)
from .coverage import clip_rect, fill_polygon
from .order import front_to_back
from .outline import all_inside, covers_image, outline, project
from .parts import accumulate_part, accumulate_segment, composite_parts, region_saturated

NOT_FINITE = -2
"""What :func:`render_frame` returns for a camera pose with a NaN or infinity in it."""

SCENE_END = len(SceneArrays._fields)
PAINT_END = SCENE_END + len(Paint._fields)
CAMERA_END = PAINT_END + len(Intrinsics._fields)
WORK_END = CAMERA_END + len(WorkBuffers._fields)
"""Where each tuple's fields end in :func:`render_frame`'s ``fields``: scene, paint, camera, work."""


@njit(cache=True)
def _group_to_camera(poses, group_offset, T_camera_world):  # pragma: no cover (jitted)
    """(G, 3, 4): each group frame in the camera frame, from pybullet's (position, quaternion x y z w)
    and ``T_camera_world`` (3, 4)."""
    G = poses.shape[0]
    out = np.empty((G, 3, 4))
    T = np.empty((3, 4))
    A = np.empty((3, 4))
    C = T_camera_world
    for g in range(G):
        x, y, z, w = poses[g, 3], poses[g, 4], poses[g, 5], poses[g, 6]
        T[0, 0], T[0, 1], T[0, 2] = 1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)
        T[1, 0], T[1, 1], T[1, 2] = 2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)
        T[2, 0], T[2, 1], T[2, 2] = 2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)
        T[0, 3], T[1, 3], T[2, 3] = poses[g, 0], poses[g, 1], poses[g, 2]
        off = group_offset[g]
        for r in range(3):  # A = T · offset (world ← group)
            for c in range(4):
                A[r, c] = T[r, 0] * off[0, c] + T[r, 1] * off[1, c] + T[r, 2] * off[2, c] + (T[r, 3] if c == 3 else 0.0)
        for r in range(3):  # camera ← group
            for c in range(4):
                out[g, r, c] = C[r, 0] * A[0, c] + C[r, 1] * A[1, c] + C[r, 2] * A[2, c] + (C[r, 3] if c == 3 else 0.0)
    return out


@njit(cache=True)
def _transform(M, vertices, vc, start, stop):  # pragma: no cover (jitted)
    for v in range(start, stop):
        for r in range(3):
            vc[v, r] = M[r, 0] * vertices[v, 0] + M[r, 1] * vertices[v, 1] + M[r, 2] * vertices[v, 2] + M[r, 3]


@njit(cache=True)
def visible(M, camera, width, height, scene, vc):  # pragma: no cover (jitted)
    """The primitives of ``scene`` that may show (bounding sphere in the view, not all behind the
    near plane) as an :class:`~evservo.world.raster.layout.InView`; their hull vertices are written
    to ``vc`` in camera coordinates (m). ``M`` (G, 3, 4): each group frame in the camera frame."""
    fx, fy, cx, cy, near = camera.fx, camera.fy, camera.cx, camera.cy, camera.near_m
    prim_int, prim_sphere, vertices = scene.prim_int, scene.prim_sphere, scene.vertices
    P = prim_int.shape[0]
    vis, key, box = np.empty(P, dtype=np.int64), np.empty(P), np.empty((P, 4), dtype=np.int64)
    sides = np.array(
        [[fx, 0.0, cx + 1.5], [-fx, 0.0, width + 0.5 - cx], [0.0, fy, cy + 1.5], [0.0, -fy, height + 0.5 - cy]]
    )  # the view's side planes, 1.5 px outside the image
    for k in range(4):
        sides[k] /= math.sqrt(sides[k, 0] ** 2 + sides[k, 1] ** 2 + sides[k, 2] ** 2)
    n_vis = 0
    for i in range(P):
        R, s = M[prim_int[i, PRIM_GROUP]], prim_sphere[i]  # s: centre (group frame), radius (m)
        c0 = R[0, 0] * s[0] + R[0, 1] * s[1] + R[0, 2] * s[2] + R[0, 3]
        c1 = R[1, 0] * s[0] + R[1, 1] * s[1] + R[1, 2] * s[2] + R[1, 3]
        c2 = R[2, 0] * s[0] + R[2, 1] * s[1] + R[2, 2] * s[2] + R[2, 3]
        if c2 + s[3] < near:
            continue
        culled = False
        for k in range(4):
            culled |= sides[k, 0] * c0 + sides[k, 1] * c1 + sides[k, 2] * c2 < -s[3]
        if culled:
            continue
        v0, n_hull = prim_int[i, PRIM_FIRST_VERTEX], prim_int[i, PRIM_HULL_VERTICES]
        _transform(R, vertices, vc, v0, v0 + n_hull)
        u0, u1, w0, w1, depth = 1e300, -1e300, 1e300, -1e300, 1e300
        for v in range(v0, v0 + n_hull):
            z = vc[v, 2]
            depth = min(depth, z)
            if z > near:
                u, w = fx * vc[v, 0] / z + cx, fy * vc[v, 1] / z + cy
                u0, u1, w0, w1 = min(u0, u), max(u1, u), min(w0, w), max(w1, w)
        if depth <= near:  # crosses the near plane: its image may reach anywhere
            u0, u1, w0, w1 = -1.0, width + 0.0, -1.0, height + 0.0
        if u1 < -1.0 or u0 > width or w1 < -1.0 or w0 > height:
            continue
        box[n_vis, BOX_U0] = int(math.floor(max(u0, -2.0))) - 1
        box[n_vis, BOX_U1] = int(math.ceil(min(u1, width + 1.0))) + 1
        box[n_vis, BOX_V0] = int(math.floor(max(w0, -2.0))) - 1
        box[n_vis, BOX_V1] = int(math.ceil(min(w1, height + 1.0))) + 1
        key[n_vis], vis[n_vis] = depth, i
        n_vis += 1
    return InView(vis[:n_vis], key[:n_vis], box[:n_vis])


@njit(cache=True)
def render_frame(poses, T_world_camera, contact_m, *fields):  # pragma: no cover (jitted)
    """Composite the scene into the work arrays, ready for a frame: ``poses`` (G, 7) each group's
    pybullet position (m) and quaternion (x, y, z, w) in the world; ``T_world_camera`` (4, 4);
    primitives overlapping by less than ``contact_m`` (m) touch; ``fields``: those of the
    :mod:`~evservo.world.raster.layout` tuples :class:`~evservo.world.raster.layout.SceneArrays`,
    :class:`~evservo.world.raster.layout.Paint`, :class:`~evservo.world.raster.layout.Intrinsics` and
    :class:`~evservo.world.raster.layout.WorkBuffers`, in turn (see the module docstring).
    Returns the part whose colour fills the rest of the image, −1 for the background, or
    :data:`NOT_FINITE` (nothing drawn) when ``T_world_camera`` holds a NaN or infinity;
    :mod:`evservo.world.raster.kernels.finish` then writes the image."""
    scene, paint = SceneArrays(*fields[:SCENE_END]), Paint(*fields[SCENE_END:PAINT_END])
    camera, work = Intrinsics(*fields[PAINT_END:CAMERA_END]), WorkBuffers(*fields[CAMERA_END:WORK_END])
    height, width = work.taken.shape
    T_camera_world = np.empty((3, 4))  # the rigid inverse: Rᵀ, −Rᵀ·t
    for r in range(3):
        for c in range(4):
            if not math.isfinite(T_world_camera[r, c]):
                return NOT_FINITE
        for c in range(3):
            T_camera_world[r, c] = T_world_camera[c, r]
        T = T_world_camera
        T_camera_world[r, 3] = -(T[0, r] * T[0, 3] + T[1, r] * T[1, 3] + T[2, r] * T[2, 3])
    M = _group_to_camera(poses, scene.group_offset, T_camera_world)
    vc = np.empty_like(scene.vertices)
    in_view = visible(M, camera, width, height, scene, vc)
    order, behind = front_to_back(in_view, camera, M, vc, scene, contact_m)
    return draw(order, behind, in_view, M, vc, camera, scene, paint, work)


@njit(cache=True)
def draw(order, behind, in_view, M, vc, camera, scene, paint, work):  # pragma: no cover (jitted)
    """Composite the primitives ``in_view.prim[order]`` front to back (see the module docstring);
    returns as :func:`render_frame` does. ``behind`` (n, n): ``behind[a, b]`` when b lies behind a."""
    height, width = work.taken.shape
    vis, key, box = in_view.prim, in_view.depth_m, in_view.box
    prim_int, vertices, face_plane, loops = scene.prim_int, scene.vertices, scene.face_plane, scene.loops
    face_loop, face_parts, part_loop, face_segs = scene.face_loop, scene.face_parts, scene.part_loop, scene.face_segs
    colours, near = paint.colours, camera.near_m
    acc, taken, row_open, mbuf, spans, rows = work.acc, work.taken, work.row_open, work.mbuf, work.spans, work.rows
    cap = scene.max_loop + 8
    px, py, pz, qx, qy, qz = np.empty(cap), np.empty(cap), np.empty(cap), np.empty(cap), np.empty(cap), np.empty(cap)
    us, vs = np.empty(cap), np.empty(cap)
    drawn = np.zeros(len(vis), dtype=np.int64)  # outline size of each primitive drawn so far (0: none)
    drawn_x, drawn_y = np.empty((len(vis), cap)), np.empty((len(vis), cap))
    channels = acc.shape[0]
    weights = np.ones(channels + 1)
    for a in order:
        i = vis[a]
        if region_saturated(taken, row_open, box[a, BOX_U0], box[a, BOX_U1], box[a, BOX_V0], box[a, BOX_V1]):
            continue  # hidden behind what is drawn already
        R, v0, n_hull = M[prim_int[i, PRIM_GROUP]], prim_int[i, PRIM_FIRST_VERTEX], prim_int[i, PRIM_HULL_VERTICES]
        uniform = prim_int[i, PRIM_UNIFORM_PART]
        if key[a] > near:  # wholly in front of the near plane: it has an outline
            project(vc, v0, n_hull, camera, us, vs)
            if _hidden(a, us, vs, n_hull, behind, drawn, drawn_x, drawn_y):
                continue
            n = outline(us, vs, n_hull, px, py)
            if n < 3:
                continue
            drawn[a] = n
            drawn_x[a, :n], drawn_y[a, :n] = px[:n], py[:n]
            if uniform >= 0:
                if covers_image(px, py, n, width, height):
                    return uniform
                n = _clipped_to_view(px, py, n, width, height, qx, qy)
                if n >= 3:
                    fill_polygon(px, py, n, colours[uniform], work)
                continue
        _transform(R, vertices, vc, v0 + n_hull, v0 + prim_int[i, PRIM_VERTICES])  # the parts' own vertices
        f0 = prim_int[i, PRIM_FIRST_FACE]
        for f in range(f0, f0 + prim_int[i, PRIM_FACES]):
            nx = R[0, 0] * face_plane[f, 0] + R[0, 1] * face_plane[f, 1] + R[0, 2] * face_plane[f, 2]
            ny = R[1, 0] * face_plane[f, 0] + R[1, 1] * face_plane[f, 1] + R[1, 2] * face_plane[f, 2]
            nz = R[2, 0] * face_plane[f, 0] + R[2, 1] * face_plane[f, 1] + R[2, 2] * face_plane[f, 2]
            first = loops[face_loop[f, FIRST]]
            if nx * vc[first, 0] + ny * vc[first, 1] + nz * vc[first, 2] >= 0.0:
                continue  # back face (or edge-on)
            q0, nq = face_parts[f, FIRST], face_parts[f, COUNT]
            if nq > 1 and face_segs[f, COUNT] > 0 and key[a] > near:  # in front of the near plane: by segments
                _accumulate_segments(f, vc, scene, paint.seg_weights, camera, width, height, mbuf, spans, rows)
                composite_parts(work)
                continue
            for q in range(q0, q0 + nq):
                n = _near_clipped(vc, loops, part_loop[q, FIRST], part_loop[q, COUNT], camera, px, py, pz, qx, qy, qz)
                n = _clipped_to_view(px, py, n, width, height, qx, qy) if n >= 3 else 0
                if n < 3:
                    continue
                if nq == 1:
                    fill_polygon(px, py, n, colours[q], work)
                else:
                    for c in range(channels):
                        weights[c + 1] = colours[q, c]
                    accumulate_part(px, py, n, weights, mbuf, spans, rows)
            if nq > 1:
                composite_parts(work)
    return -1


@njit(cache=True)
def _hidden(a, us, vs, nv, behind, drawn, drawn_x, drawn_y):  # pragma: no cover (jitted)
    """True when a primitive drawn already lies in front of primitive ``a`` and its outline holds all
    of a's projected hull vertices (us, vs)[:nv]."""
    for b in range(len(drawn)):
        if drawn[b] >= 3 and behind[b, a] and all_inside(us, vs, nv, drawn_x[b], drawn_y[b], drawn[b]):
            return True
    return False


@njit(cache=True)
def _accumulate_segments(
    f, vc, scene, seg_weights, camera, width, height, mbuf, spans, rows
):  # pragma: no cover (jitted)
    """Face f's weighted segments into ``mbuf``, signed by the winding of the face's image."""
    fx, fy, cx, cy = camera.fx, camera.fy, camera.cx, camera.cy
    loops, seg_ends = scene.loops, scene.seg_ends
    area2 = 0.0
    start, count = scene.face_loop[f, FIRST], scene.face_loop[f, COUNT]
    for k in range(count):
        i, j = loops[start + k], loops[start + (k + 1) % count]
        ui, vi = fx * vc[i, 0] / vc[i, 2] + cx, fy * vc[i, 1] / vc[i, 2] + cy
        uj, vj = fx * vc[j, 0] / vc[j, 2] + cx, fy * vc[j, 1] / vc[j, 2] + cy
        area2 += ui * vj - uj * vi
    sign = 1.0 if area2 < 0.0 else -1.0
    s0 = scene.face_segs[f, FIRST]
    for s in range(s0, s0 + scene.face_segs[f, COUNT]):
        i, j = seg_ends[s, 0], seg_ends[s, 1]  # from, to
        accumulate_segment(
            fx * vc[i, 0] / vc[i, 2] + cx,
            fy * vc[i, 1] / vc[i, 2] + cy,
            fx * vc[j, 0] / vc[j, 2] + cx,
            fy * vc[j, 1] / vc[j, 2] + cy,
            sign,
            seg_weights[s],
            mbuf,
            spans,
            rows,
            width,
            height,
        )


@njit(cache=True)
def _clipped_to_view(px, py, n, width, height, qx, qy):  # pragma: no cover (jitted)
    """The projected polygon (px, py)[:n] clipped to [−1, W] × [−1, H]; its new size (0: outside)."""
    x_lo, x_hi, y_lo, y_hi = px[:n].min(), px[:n].max(), py[:n].min(), py[:n].max()
    if x_hi < -1.0 or x_lo > width or y_hi < -1.0 or y_lo > height:
        return 0
    if x_lo < -1.0 or x_hi > width or y_lo < -1.0 or y_hi > height:
        return clip_rect(px, py, n, -1.0, width + 0.0, -1.0, height + 0.0, qx, qy)
    return n


@njit(cache=True)
def _near_clipped(vc, loops, start, count, camera, px, py, pz, qx, qy, qz):  # pragma: no cover (jitted)
    """Polygon ``loops[start:start+count]`` (camera coordinates) clipped to z ≥ near and projected to
    pixels, into (px, py); returns its vertex count."""
    fx, fy, cx, cy, near = camera.fx, camera.fy, camera.cx, camera.cy, camera.near_m
    all_in = True
    for k in range(count):
        v = loops[start + k]
        px[k], py[k], pz[k] = vc[v, 0], vc[v, 1], vc[v, 2]
        all_in &= pz[k] >= near
    m = count
    if not all_in:
        m = 0
        for k in range(count):
            j = (k + 1) % count
            di, dj = pz[k] - near, pz[j] - near
            if di >= 0.0:
                qx[m], qy[m], qz[m] = px[k], py[k], pz[k]
                m += 1
            if (di >= 0.0) != (dj >= 0.0):
                t = di / (di - dj)
                qx[m], qy[m], qz[m] = px[k] + t * (px[j] - px[k]), py[k] + t * (py[j] - py[k]), near
                m += 1
        for k in range(m):
            px[k], py[k], pz[k] = qx[k], qy[k], qz[k]
    for k in range(m):
        px[k], py[k] = fx * px[k] / pz[k] + cx, fy * py[k] / pz[k] + cy
    return m
