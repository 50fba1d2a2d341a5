"""The DVS model's per-pixel work, in numba: threshold crossings of one sample interval, and the
sample's events (signal and noise merged in time, the refractory filter, the EVENT_DTYPE records).
Flat arrays over the pixel grid (index ``y * width + x``); times in µs."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .config import CROSSING_TOLERANCE


@njit(cache=True, nogil=True)
def threshold_crossings(image, image_prev, l_prev, l_ref, thr_on, thr_off, log_eps, t0, t1):  # pragma: no cover
    """Signal events of the interval ``(t0, t1]`` from the new linear image ``image`` (flat).

    Only pixels whose intensity changed are visited (an unchanged pixel cannot cross: its level
    was left within a threshold of its reference). Updates ``image_prev``, ``l_prev`` (log
    intensity) and ``l_ref`` (reference, one threshold per event) in place. Each event's time is
    where the log intensity, linear in time between the samples, crosses its level, rounded up
    to a whole µs in ``(t0, t1]``. Returns (pixel index, time µs, polarity 1 ON / 0 OFF), ordered
    by pixel then time.
    """
    n_px = image.size
    cap = 64
    pix = np.empty(cap, np.int64)
    t = np.empty(cap, np.int64)
    p = np.empty(cap, np.int8)
    dt = float(t1 - t0)
    j = 0
    for i in range(n_px):
        value = image[i]
        if value == image_prev[i]:
            continue
        image_prev[i] = value
        l_new = math.log(value + log_eps)
        d = l_new - l_ref[i]
        if d > 0.0:
            n = int(math.floor(d / thr_on[i] + CROSSING_TOLERANCE))
            step = thr_on[i]
        else:
            n = int(math.floor(-d / thr_off[i] + CROSSING_TOLERANCE))
            step = -thr_off[i]
        if n > 0:
            if j + n > cap:
                while j + n > cap:
                    cap *= 2
                pix = _grow(pix, cap, j)
                t = _grow(t, cap, j)
                p = _grow(p, cap, j)
            span = l_new - l_prev[i]
            for k in range(1, n + 1):
                level = l_ref[i] + k * step
                f = (level - l_prev[i]) / span if span != 0.0 else 1.0
                f = min(max(f, 0.0), 1.0)
                pix[j] = i
                t[j] = min(max(int(math.ceil(t0 + f * dt)), t0 + 1), t1)
                p[j] = 1 if step > 0 else 0
                j += 1
            l_ref[i] += n * step
        l_prev[i] = l_new
    return pix[:j], t[:j], p[:j]


@njit(cache=True, nogil=True)
def _grow(a, cap, n):  # pragma: no cover (jitted)
    out = np.empty(cap, a.dtype)
    out[:n] = a[:n]
    return out


@njit(cache=True, nogil=True)
def all_finite_non_negative(image):  # pragma: no cover (jitted)
    """True when every value of the flat ``image`` is finite and >= 0."""
    for i in range(image.size):
        v = image[i]
        if not (v >= 0.0 and v < np.inf):
            return False
    return True


@njit(cache=True, nogil=True)
def emit_events(pix_s, t_s, p_s, pix_n, t_n, p_n, last_t, refractory_us, latency_us, width, out):  # pragma: no cover
    """The sample's events into ``out`` (EVENT_DTYPE, room for all of them); returns how many.

    Signal ``(pix_s, t_s, p_s)`` and noise ``(pix_n, t_n, p_n)`` are merged in time order (a stable
    sort of signal then noise, so equal times keep that order), the refractory filter drops an event
    less than ``refractory_us`` after its pixel's last kept one (``last_t`` updated in place; with
    ``refractory_us`` 0 every event is kept and sets it), and each event is written with
    ``latency_us`` added to its time and its pixel index split into ``x = i % width``,
    ``y = i // width``."""
    n_s, n_n = t_s.size, t_n.size
    n = n_s + n_n
    pix = np.empty(n, np.int64)
    t = np.empty(n, np.int64)
    p = np.empty(n, np.int8)
    pix[:n_s], t[:n_s], p[:n_s] = pix_s, t_s, p_s
    pix[n_s:], t[n_s:], p[n_s:] = pix_n, t_n, p_n
    order = np.argsort(t, kind="mergesort") if n > 1 else np.arange(n)
    kept = 0
    for k in range(n):
        j = order[k]
        i = pix[j]
        if refractory_us > 0:
            if t[j] - last_t[i] < refractory_us:
                continue
        last_t[i] = t[j]
        out[kept].t = t[j] + latency_us
        out[kept].x = i % width
        out[kept].y = i // width
        out[kept].p = p[j]
        kept += 1
    return kept
