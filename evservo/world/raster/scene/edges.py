"""The boundaries of a face's coloured parts as weighted segments, found once per scene.

The signed-area accumulation of :mod:`evservo.world.raster.kernels.coverage` is linear in the edges:
a face of parts P₁ … Pₙ of colours c₁ … cₙ gives each pixel Σ cᵢ·coverage(Pᵢ) by summing every
part's edges weighted (1, cᵢ) (coverage, colour). An edge two abutting parts share appears
twice, once each way, and so contributes (1, cᵢ) − (1, cⱼ) = (0, cᵢ − cⱼ): nothing to the
coverage, and nothing at all between parts of one colour. So the parts' edges are cut where a
vertex of another part lies on them (T-junctions), the pieces are summed by their end points,
and only the pieces whose sum is not zero are kept: for the textured top's 49 parts, the slab's
outline and the lines between different colours (the long seams between same-coloured columns
vanish). The renderer then accumulates these segments instead of every part's every edge.
"""

from __future__ import annotations

import numpy as np

_ON_EDGE_M = 1e-9
"""A vertex this close to an edge (m), strictly between its ends, splits it."""


def face_segments(loops: list[list[int]], colours: list[np.ndarray], vertices: np.ndarray):
    """Weighted segments of the parts ``loops`` (vertex indices into ``vertices`` (V, 3), each loop
    counter-clockwise seen from outside) of colours ``colours`` (rgb 0..1 each).

    Returns ``(ends (S, 2) vertex indices, coverage weight (S,), colour weight (S, 3))``: segment s
    from ``ends[s, 0]`` to ``ends[s, 1]`` carries the sum, over the parts having it on their
    boundary, of (±1, ±colour), + where the part runs from the first end to the second."""
    used = sorted({v for loop in loops for v in loop})
    points = vertices[used]
    total: dict = {}
    for loop, rgb in zip(loops, colours):
        for a, b in zip(loop, list(loop[1:]) + [loop[0]]):
            for u, v in zip(*_pieces(a, b, used, points, vertices)):
                key, sign = ((u, v), 1.0) if u < v else ((v, u), -1.0)
                cover, colour = total.get(key, (0.0, np.zeros(3)))
                total[key] = (cover + sign, colour + sign * np.asarray(rgb, dtype=np.float64))
    kept = [
        (key, cover, colour) for key, (cover, colour) in total.items() if cover != 0.0 or np.abs(colour).max() > 1e-12
    ]
    ends = np.array([key for key, _, _ in kept], dtype=np.int64).reshape(-1, 2)
    cover = np.array([c for _, c, _ in kept], dtype=np.float64)
    colour = np.array([c for _, _, c in kept], dtype=np.float64).reshape(-1, 3)
    return ends, cover, colour


def _pieces(a: int, b: int, used: list[int], points: np.ndarray, vertices: np.ndarray):
    """Edge a→b cut at the vertices of ``used`` lying on it: (starts, stops) of the pieces, in order."""
    pa, d = vertices[a], vertices[b] - vertices[a]
    t = (points - pa) @ d / (d @ d)
    off = np.linalg.norm(points - pa - np.outer(t, d), axis=1)
    length = np.sqrt(d @ d)
    inside = (t * length > _ON_EDGE_M) & ((1.0 - t) * length > _ON_EDGE_M) & (off < _ON_EDGE_M)
    chain = [a] + [used[k] for k in np.argsort(t) if inside[k]] + [b]
    return chain[:-1], chain[1:]
