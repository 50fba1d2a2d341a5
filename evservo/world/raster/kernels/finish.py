"""The last pass of a frame (numba kernels): the background where the primitives left room, the
image in its output type, and the work arrays made ready for the next frame.

Only the columns a frame composited into (``touch``, per row) hold colour; the rest of each row is
background alone, written without reading the work arrays.
"""

from __future__ import annotations

import math

from numba import njit

from ..layout import EMPTY_HI, EMPTY_LO, WorkBuffers


@njit(cache=True)
def finish_float(background, out, *work):  # pragma: no cover (jitted)
    """``out`` (H, W, C) float64 = gathered colour + (1 − taken) · ``background`` (C,), from the work
    arrays (the fields of a :class:`~evservo.world.raster.layout.WorkBuffers`, passed one by one as
    :func:`~evservo.world.raster.kernels.frame.render_frame` takes them), left ready for the next frame."""
    work = WorkBuffers(*work)
    acc, taken, row_open, touch = work.acc, work.taken, work.row_open, work.touch
    channels, height, width = acc.shape
    for r in range(height):
        lo, hi = max(touch[r, 0], 0), min(touch[r, 1], width - 1)
        o_row = out[r]
        for ch in range(channels):
            b = background[ch]
            for k in range(width):
                o_row[k, ch] = b
            if lo <= hi:
                a_row, t_row = acc[ch, r, lo : hi + 1], taken[r, lo : hi + 1]
                o_part = o_row[lo : hi + 1]
                for k in range(a_row.size):
                    o_part[k, ch] = a_row[k] + (1.0 - t_row[k]) * b
                    a_row[k] = 0.0
        if lo <= hi:
            taken[r, lo : hi + 1] = 0.0
        touch[r, 0], touch[r, 1] = EMPTY_LO, EMPTY_HI
    row_open[:] = width


@njit(cache=True)
def finish_uint8(background, out, *work):  # pragma: no cover (jitted)
    """As :func:`finish_float` into uint8 ``out`` (H, W, C): floor(255 · value), as the TinyRenderer
    truncates its colours (measured: material 0.5 → 127, 0.05 → 12); 1e-6 of a level absorbs the
    rounding of coverage sums that should be whole."""
    work = WorkBuffers(*work)
    acc, taken, row_open, touch = work.acc, work.taken, work.row_open, work.touch
    channels, height, width = acc.shape
    for r in range(height):
        lo, hi = max(touch[r, 0], 0), min(touch[r, 1], width - 1)
        o_row = out[r]
        for ch in range(channels):
            b = background[ch]
            level = min(255, max(0, int(math.floor(b * 255.0 + 1e-6))))
            for k in range(width):
                o_row[k, ch] = level
            if lo <= hi:
                a_row, t_row = acc[ch, r, lo : hi + 1], taken[r, lo : hi + 1]
                o_part = o_row[lo : hi + 1]
                for k in range(a_row.size):
                    v = math.floor((a_row[k] + (1.0 - t_row[k]) * b) * 255.0 + 1e-6)
                    o_part[k, ch] = min(255, max(0, int(v)))
                    a_row[k] = 0.0
        if lo <= hi:
            taken[r, lo : hi + 1] = 0.0
        touch[r, 0], touch[r, 1] = EMPTY_LO, EMPTY_HI
    row_open[:] = width
