"""What the per-frame kernels take: the named tuples that group their arrays, and the names of
their columns and codes. The contract between scene preparation (:mod:`evservo.world.raster.scene`)
and the kernels (:mod:`evservo.world.raster.kernels`).

numba takes the named tuples as arguments (typed field by field) and reads the column names as
compile-time constants: a kernel compiled with ``prim_int[i, PRIM_HULL_VERTICES]`` is the kernel
with ``prim_int[i, 5]``. numba's on-disk cache does not see a change of these constants (it keys
on the kernel's own source file): clear ``__pycache__`` after changing one.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

# -- the columns of SceneArrays.prim_int (P, 7), one row per primitive --------------------------
PRIM_GROUP = 0
"""The rigid group whose frame the primitive is stored in (index into ``group_offset`` and the poses)."""
PRIM_FIRST_VERTEX = 1
"""Its first row in ``vertices``: the hull's vertices first, then those only its parts use."""
PRIM_VERTICES = 2
"""How many rows of ``vertices`` it owns (hull and parts)."""
PRIM_FIRST_FACE = 3
"""Its first hull face (row of ``face_plane``, ``face_loop``, ``face_parts``, ``face_segs``)."""
PRIM_FACES = 4
"""How many hull faces it has."""
PRIM_HULL_VERTICES = 5
"""How many of its vertices are the hull's (they come first)."""
PRIM_UNIFORM_PART = 6
"""The part (row of ``part_rgb``) whose colour the whole primitive has; −1 when it has several."""

# -- (first, count) rows: face_loop, face_parts, part_loop, face_segs ------------------------------
FIRST, COUNT = 0, 1
"""Columns of a (first, count) row: the first index into the array it points to, and how many."""

# -- SceneArrays.sep_kind (P, P): how the order of a pair of primitives is settled ----------------
SEP_ACROSS_GROUPS = 0
"""Different rigid groups (or the pair of a primitive with itself): a separating face plane is
searched per frame, in the camera frame."""
SEP_PLANE = 1
"""One group, and ``sep[i, j]`` is a plane (n, d) with i inside (n·x ≤ d) and j outside, in the
group's frame: the side the camera is on decides."""
SEP_INTERPENETRATING = 2
"""One group, no face plane separates them (they interpenetrate): a ray through their overlap decides."""

# -- the columns of InView.box (n, 4) -------------------------------------------------------------
BOX_U0, BOX_U1, BOX_V0, BOX_V1 = 0, 1, 2, 3
"""A primitive's pixel bounding box: first and last column, first and last row (a little wide)."""


class SceneArrays(NamedTuple):
    """The scene packed for the kernels (all in group frames, metres), built once per scene by
    :mod:`evservo.world.raster.scene.pack`.

    ``group_offset`` (G, 4, 4): the group frame in the frame pybullet reports for it (the base's
    inertial frame or the link frame). ``prim_int`` (P, 7): one row per primitive, columns
    :data:`PRIM_GROUP` … :data:`PRIM_UNIFORM_PART`. ``prim_sphere`` (P, 4): bounding sphere centre
    and radius. ``vertices`` (V, 3). ``face_plane`` (F, 4): outward normal and offset.
    ``face_loop`` (F, 2): (first, count) into ``loops`` of the hull face; ``face_parts`` (F, 2):
    (first, count) of its parts. ``part_loop`` (Q, 2): (first, count) into ``loops``; ``part_rgb``
    (Q, 3): its colour 0..1. ``loops`` (L,): vertex indices, counter-clockwise from outside.
    ``face_segs`` (F, 2): (first, count) of the segments of a face of several parts (count 0 for
    one part): ``seg_ends`` (S, 2) vertex indices (from, to), ``seg_cover`` (S,) and ``seg_rgb``
    (S, 3) their weights (:mod:`evservo.world.raster.scene.edges`). ``sep`` (P, P, 4) and
    ``sep_kind`` (P, P) int8: how pairs are ordered (:data:`SEP_ACROSS_GROUPS`, :data:`SEP_PLANE`,
    :data:`SEP_INTERPENETRATING`). ``max_loop``: the most vertices of any loop or hull (≥ 3).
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


class Paint(NamedTuple):
    """The scene's colours in the output's C channels (3: RGB, 1: Rec. 601 grey), 0..1:
    ``colours`` (Q, C) each part's, ``seg_weights`` (S, C + 1) each segment's (coverage, colour)
    weights, ``background`` (C,) where no surface is."""

    colours: np.ndarray
    seg_weights: np.ndarray
    background: np.ndarray


class Intrinsics(NamedTuple):
    """The pinhole camera the kernels project with: focal lengths and principal point (px), the
    near plane (m). ``u = fx·X/Z + cx``, ``v = fy·Y/Z + cy`` in the camera frame (OpenCV axes)."""

    fx: float
    fy: float
    cx: float
    cy: float
    near_m: float


class InView(NamedTuple):
    """The primitives that may show in this frame (:func:`evservo.world.raster.kernels.frame.visible`):
    ``prim`` (n,) their indices, ``depth_m`` (n,) their nearest hull vertex depth, ``box`` (n, 4)
    their pixel bounding boxes (columns :data:`BOX_U0` … :data:`BOX_V1`)."""

    prim: np.ndarray
    depth_m: np.ndarray
    box: np.ndarray


# -- the columns of WorkBuffers.spans (H + 2, 4) and its empty values -----------------------------
LEFT_LO, LEFT_HI, RIGHT_LO, RIGHT_HI = 0, 1, 2, 3
"""A row's column span of a polygon's left chain (which adds coverage) and right chain (which takes it away)."""
EMPTY_LO, EMPTY_HI = 1 << 30, -(1 << 30)
"""An empty span (lo > hi), in ``spans``, ``touch`` and ``rows``."""


class WorkBuffers(NamedTuple):
    """A camera's work arrays for a W × H image of C channels, ready for a frame between frames
    (:func:`new_buffers`; the kernels leave them so). Pixel coordinates as docs/conventions.md.

    ``acc`` (C, H, W): colour gathered per pixel; ``taken`` (H, W): area covered (0..1);
    ``row_open`` (H,): pixels of each row not yet saturated; ``touch`` (H, 2): the columns (lo, hi)
    each row was composited into; ``buf`` (1, H + 2, W + 3): one polygon's signed-area pieces,
    zero; ``mbuf`` (C + 1, H + 2, W + 3): a face of several parts' (coverage, colour) pieces, zero;
    ``spans`` (H + 2, 4): per row the chains' column spans (:data:`LEFT_LO` …), empty; ``rows``
    (2,): the first and last row a face of several parts reached, empty (buffer rows and columns
    are offset by 1)."""

    acc: np.ndarray
    taken: np.ndarray
    row_open: np.ndarray
    touch: np.ndarray
    buf: np.ndarray
    mbuf: np.ndarray
    spans: np.ndarray
    rows: np.ndarray


def new_buffers(width: int, height: int, channels: int) -> WorkBuffers:
    """Work arrays for a W × H image with C channels, ready for a frame."""
    acc = np.zeros((channels, height, width))
    taken = np.zeros((height, width))
    row_open = np.full(height, width, dtype=np.int64)
    touch = np.tile(np.array([EMPTY_LO, EMPTY_HI], dtype=np.int64), (height, 1))
    buf = np.zeros((1, height + 2, width + 3))
    mbuf = np.zeros((channels + 1, height + 2, width + 3))
    spans = np.tile(np.array([EMPTY_LO, EMPTY_HI, EMPTY_LO, EMPTY_HI], dtype=np.int64), (height + 2, 1))
    rows = np.array([EMPTY_LO, EMPTY_HI], dtype=np.int64)
    return WorkBuffers(acc, taken, row_open, touch, buf, mbuf, spans, rows)
