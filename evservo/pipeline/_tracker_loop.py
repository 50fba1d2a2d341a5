"""The per-event loop of :mod:`evservo.pipeline.tracker` and the report at a packet end (numba).

State layout, masses relative to the reference time, and the per-cluster operations: see
:mod:`evservo.pipeline._tracker_kernels`. A cluster may become the tracked one when it is supported
and at least ``MIN_TRACKED_AGE_US`` old (``TrackerConfig.tracked_min_age_taus``; *eligible*). The
tracked slot is updated event by event: before an event at t, if the tracked cluster is no longer
supported, the most supported eligible one takes over; after it, the updated cluster takes over if
it is eligible and its support exceeds the tracked one's ``switch_ratio`` times (supports of clusters
that receive no event decay alike, so their ratio changes only at their own events). The report
applies the first rule at the packet end without changing the state.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from ._tracker_kernels import (
    BIRTH_T,
    CXX,
    CXY,
    CYY,
    E_POS,
    E_SUP,
    EXPIRE,
    GROWTH_TABLE_US,
    HX,
    HY,
    LAM_ACROSS,
    LAM_ALONG,
    LAST_EVENT_T,
    MIN_TRACKED_AGE_US,
    N_EVENTS,
    NO_EVENT_US,
    RENORMALISE_TAUS,
    SUP_MASS,
    SWITCH_RATIO,
    T_REF,
    TAU_POS_US,
    TAU_SUP_US,
    THRESHOLD,
    TRACKED,
    VX,
    VY,
    _absorb,
    _claim_form,
    _merge_overlapping,
    _predicted,
    _seed,
    renormalise,
)


@nb.njit(cache=True, nogil=True, error_model="numpy", inline="always")
def eligible(ids, fs, ist, k, t, supported_mass, par):
    """Whether slot k may become the tracked cluster at t (µs): live, a stored support mass >= ``supported_mass``
    and at least ``MIN_TRACKED_AGE_US`` old."""
    return ids[k] >= 0 and fs[k, SUP_MASS] >= supported_mass and t - ist[k, BIRTH_T] >= par[MIN_TRACKED_AGE_US]


@nb.njit(cache=True, nogil=True, error_model="numpy", inline="always")
def most_supported(ids, fs, ist, t, supported_mass, par):
    """Slot of the most supported cluster eligible at t (:func:`eligible`; ties: lower id), or −1."""
    best = -1
    for k in range(ids.shape[0]):
        if not eligible(ids, fs, ist, k, t, supported_mass, par):
            continue
        if (
            best < 0
            or fs[k, SUP_MASS] > fs[best, SUP_MASS]
            or (fs[k, SUP_MASS] == fs[best, SUP_MASS] and ids[k] < ids[best])
        ):
            best = k
    return best


@nb.njit(cache=True, nogil=True, error_model="numpy", inline="always")
def tracked_slot(ids, fs, ist, tracked, t, supported_mass, par):
    """The tracked slot at t: the kept one while it is supported, else the most supported eligible one (or −1)."""
    if tracked >= 0 and ids[tracked] >= 0 and fs[tracked, SUP_MASS] >= supported_mass:
        return tracked
    return most_supported(ids, fs, ist, t, supported_mass, par)


@nb.njit(cache=True, nogil=True, error_model="numpy")
def track_packet(events, width, height, ids, fs, ist, ctl, clock, growth, par):
    """Process each event at its own time: claim (deepest in a claim ellipse) or seed, merge, track.

    Returns (error, index): 0 when done; 1 when event ``index`` lies outside the ``width`` × ``height``
    sensor, 2 when it comes before the event preceding it. The packet is checked before any state
    changes, so an error leaves the tracker as it was.
    """
    last = ctl[LAST_EVENT_T]
    for i in range(events.shape[0]):
        if events[i].x >= width or events[i].y >= height:
            return 1, i
        if events[i].t < last:
            return 2, i
        last = events[i].t
    n_slots = ids.shape[0]
    horizon_us = RENORMALISE_TAUS * min(par[TAU_POS_US], par[TAU_SUP_US])
    for i in range(events.shape[0]):
        t = events[i].t
        ex = np.float64(events[i].x)
        ey = np.float64(events[i].y)
        shift = np.float64(t - ctl[T_REF])
        if ctl[LAST_EVENT_T] == NO_EVENT_US or shift < 0.0 or shift > horizon_us:
            renormalise(ids, fs, ctl, clock, t, par)
        else:
            dt = t - ctl[LAST_EVENT_T]
            if dt < GROWTH_TABLE_US:
                clock[E_POS] *= growth[0, dt]
                clock[E_SUP] *= growth[1, dt]
            else:
                clock[E_POS] = math.exp(shift / par[TAU_POS_US])
                clock[E_SUP] = math.exp(shift / par[TAU_SUP_US])
        e_pos, e_sup = clock[E_POS], clock[E_SUP]
        ctl[LAST_EVENT_T] = t
        supported_mass, expire_mass = par[THRESHOLD] * e_sup, par[EXPIRE] * e_sup
        ctl[TRACKED] = tracked_slot(ids, fs, ist, ctl[TRACKED], t, supported_mass, par)
        best, best_q, free = -1, 1.0, -1
        for k in range(n_slots):
            if ids[k] >= 0 and fs[k, SUP_MASS] < expire_mass:
                ids[k] = -1
            if ids[k] < 0:
                if free < 0:
                    free = k
                continue
            px, py = _predicted(fs, ist, k, t)
            q = _claim_form(fs, k, ex - px, ey - py)
            if q < best_q:
                best, best_q = k, q
        if best >= 0:
            _absorb(fs, ist, best, t, ex, ey, e_pos, e_sup, par)
            k = best
        elif free >= 0:
            _seed(ids, fs, ist, ctl, free, t, ex, ey, e_pos, e_sup, par)
            k = free
        else:
            continue  # every slot is live and none claims the event: dropped, as jAER does
        k = _merge_overlapping(ids, fs, ist, ctl, k, t, e_sup, par)
        tracked = ctl[TRACKED]
        if k != tracked and eligible(ids, fs, ist, k, t, supported_mass, par):
            if tracked < 0 or fs[k, SUP_MASS] > par[SWITCH_RATIO] * fs[tracked, SUP_MASS]:
                ctl[TRACKED] = k
    return 0, 0


@nb.njit(cache=True, nogil=True, error_model="numpy")
def report(ids, fs, ist, ctl, clock, par, t, out, features):
    """Clusters live at t into ``out`` (TRACKER_CLUSTER_DTYPE), sorted by id, and the tracked one's features.

    Returns (number of live clusters, the tracked cluster's id or −1). ``features`` (17,) float64
    receives the tracked cluster's centre x, y (px), orientation (rad), axis length 2a (px), velocity
    vx, vy (px/s), the points P1, P2, V1, V2 (x, y each; P1, P2 = M ± a (cos θ, sin θ),
    V1, V2 = M ± R90 (P1 − M) with R90 (dx, dy) = (−dy, dx), the construction of ``avf_from_points``)
    and its second moments cxx, cxy, cyy (px², unclamped: the axis confidence's input).
    Positions are extrapolated and supports decayed to t; the state is not changed.
    """
    if ctl[LAST_EVENT_T] == NO_EVENT_US:
        return 0, -1
    # support now = stored mass × decay, with the clock of the last event (t >= it)
    decay = 1.0 / (clock[E_SUP] * math.exp(np.float64(t - ctl[LAST_EVENT_T]) / par[TAU_SUP_US]))
    supported_mass = par[THRESHOLD] / decay if decay > 0.0 else math.inf
    live = np.empty(ids.shape[0], dtype=np.int64)
    n = 0
    for k in range(ids.shape[0]):
        if ids[k] >= 0 and fs[k, SUP_MASS] * decay >= par[EXPIRE]:
            live[n] = k
            n += 1
    order = np.argsort(ids[live[:n]])
    for j in range(n):
        k = live[order[j]]
        o = out[j]
        o.id = ids[k]
        o.x, o.y = _predicted(fs, ist, k, t)
        o.vx = fs[k, VX]
        o.vy = fs[k, VY]
        o.half_length_px = math.sqrt(3.0 * fs[k, LAM_ALONG])
        o.half_width_px = math.sqrt(3.0 * fs[k, LAM_ACROSS])
        o.orientation_rad = math.atan2(fs[k, HY], fs[k, HX])
        o.support = fs[k, SUP_MASS] * decay
        o.age_us = t - ist[k, BIRTH_T]
        o.n_events = ist[k, N_EVENTS]
        o.supported = fs[k, SUP_MASS] >= supported_mass
    tracked = tracked_slot(ids, fs, ist, ctl[TRACKED], t, supported_mass, par)
    if tracked < 0:
        return n, -1
    mx, my = _predicted(fs, ist, tracked, t)
    a = math.sqrt(3.0 * fs[tracked, LAM_ALONG])
    hx, hy = a * fs[tracked, HX], a * fs[tracked, HY]  # P1 − M
    features[0], features[1] = mx, my
    features[2] = math.atan2(fs[tracked, HY], fs[tracked, HX])
    features[3] = 2.0 * a
    features[4], features[5] = fs[tracked, VX], fs[tracked, VY]
    features[6], features[7], features[8], features[9] = mx + hx, my + hy, mx - hx, my - hy
    features[10], features[11], features[12], features[13] = mx - hy, my + hx, mx + hy, my - hx
    features[14], features[15], features[16] = fs[tracked, CXX], fs[tracked, CXY], fs[tracked, CYY]
    return n, ids[tracked]
