"""Numba kernels of :mod:`evservo.pipeline.tracker`: the per-event work, on state arrays.

State (K = max_clusters slots): ``ids[k]`` int64 cluster id or −1 (free slot); ``fs[k, f]`` float64
(position px at the slot's last event, velocity px/s, second moments px², the signed major axis as
a unit vector, the clamped variances along and across it px², the claim ellipse's inverse squared
semi-axes, and three masses); ``ist[k, f]`` int64 (last event and birth µs, events absorbed);
``ctl`` int64 (next id, tracked slot or −1, last event µs, reference time µs). ``par`` float64 holds
the configuration in kernel units (:func:`evservo.pipeline.tracker.kernel_parameters`).

Masses are kept relative to the reference time t_ref: a mass m(t) decaying with τ is stored as
m(t)·e^((t − t_ref)/τ), which does not change between events. An event at t adds E(t) = e^((t − t_ref)/τ)
to it, and every comparison of masses at t (support threshold, expiry, which is larger) needs no
per-cluster exponential. ``clock`` float64 holds E_pos and E_sup at the last event; the next event's are
these times e^(Δt/τ), from a table for Δt < ``GROWTH_TABLE_US`` µs. The reference moves (all stored masses
rescaled, the clock back to 1) at the first event, when time goes back before it (after ``reset``), and once
t − t_ref exceeds ``RENORMALISE_TAUS`` time constants: all at events, a function of the event sequence only.
The birth weight e^((birth − t_ref)/τ_pos) gives the maturity 1 − e^(−age/τ_pos) = 1 − it / E_pos(t).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

X, Y, VX, VY, CXX, CXY, CYY, HX, HY, LAM_ALONG, LAM_ACROSS, INV_A2, INV_B2, POS_MASS, SUP_MASS, BIRTH_WEIGHT = range(16)
N_FLOAT = 16
LAST_T, BIRTH_T, N_EVENTS = range(3)
N_INT = 3
NEXT_ID, TRACKED, LAST_EVENT_T, T_REF = range(4)
N_CTL = 4
NO_EVENT_US = np.iinfo(np.int64).min
"""``ctl[LAST_EVENT_T]`` before the first event."""
E_POS, E_SUP = range(2)
GROWTH_TABLE_US = 1024
(
    TAU_POS_US,
    TAU_VEL_S,
    TAU_SUP_US,
    THRESHOLD,
    EXPIRE,
    LAM0,
    LAM_MIN,
    LAM_MAX,
    CLAIM_SCALE2,
    MIN_SPEED2,
    MERGE_COS,
    SWITCH_RATIO,
    MIN_TRACKED_AGE_US,
) = range(13)
N_PAR = 13
HEADING_COS2 = 0.25
"""cos²(60°): the velocity sets the front of the axis only when the axis lies within 60° of it."""
RENORMALISE_TAUS = 100.0
"""The reference time moves when an event comes more than this many time constants after it (e^100 < 1e44)."""


@nb.njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _predicted(fs, ist, k, t):
    """Position (px) of slot k extrapolated to time t (µs) with its velocity."""
    dt_s = (t - ist[k, LAST_T]) * 1e-6
    return fs[k, X] + fs[k, VX] * dt_s, fs[k, Y] + fs[k, VY] * dt_s


@nb.njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _claim_form(fs, k, dx, dy):
    """Scaled distance² of an offset (dx, dy) px from slot k's centre: < 1 inside its claim ellipse."""
    u = dx * fs[k, HX] + dy * fs[k, HY]
    w = dy * fs[k, HX] - dx * fs[k, HY]
    return u * u * fs[k, INV_A2] + w * w * fs[k, INV_B2]


@nb.njit(cache=True, nogil=True, error_model="numpy", inline="always")
def renormalise(ids, fs, ctl, clock, t, par):
    """Move the reference time to t: rescale every live slot's stored masses; the event weights become 1."""
    shift = np.float64(t - ctl[T_REF])
    sup = math.exp(-shift / par[TAU_SUP_US])
    pos = math.exp(-shift / par[TAU_POS_US])
    for k in range(ids.shape[0]):
        if ids[k] >= 0:
            fs[k, SUP_MASS] *= sup
            fs[k, POS_MASS] *= pos
            fs[k, BIRTH_WEIGHT] *= pos
    ctl[T_REF] = t
    clock[E_POS] = clock[E_SUP] = 1.0


def growth_table(par) -> np.ndarray:
    """(2, GROWTH_TABLE_US): e^(Δt/τ_pos) and e^(Δt/τ_sup) for Δt = 0, 1, … µs (numpy, at construction)."""
    dt = np.arange(GROWTH_TABLE_US, dtype=np.float64)
    return np.exp(np.stack((dt / par[TAU_POS_US], dt / par[TAU_SUP_US])))


@nb.njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _update_shape(fs, k, par):
    """Major axis (signed unit vector), clamped variances and claim ellipse of slot k from its moments.

    The axis keeps the side nearest its previous direction; above the heading speed, when it
    lies within 60° of the velocity's line, it points along the velocity (the object's front).
    """
    p, q, r = fs[k, CXX], fs[k, CXY], fs[k, CYY]
    half = 0.5 * (p - r)
    root = math.sqrt(half * half + q * q)
    mean = 0.5 * (p + r)
    ex, ey = (half + root, q) if half >= 0.0 else (q, root - half)
    norm2 = ex * ex + ey * ey
    if norm2 > 1e-24:
        inv = 1.0 / math.sqrt(norm2)
        ex *= inv
        ey *= inv
        if ex * fs[k, HX] + ey * fs[k, HY] < 0.0:
            ex, ey = -ex, -ey
        fs[k, HX], fs[k, HY] = ex, ey
    vx, vy = fs[k, VX], fs[k, VY]
    speed2 = vx * vx + vy * vy
    along = fs[k, HX] * vx + fs[k, HY] * vy
    if speed2 >= par[MIN_SPEED2] and along < 0.0 and along * along >= HEADING_COS2 * speed2:
        fs[k, HX], fs[k, HY] = -fs[k, HX], -fs[k, HY]
    lam_along = min(max(mean + root, par[LAM_MIN]), par[LAM_MAX])
    lam_across = min(max(mean - root, par[LAM_MIN]), par[LAM_MAX])
    fs[k, LAM_ALONG], fs[k, LAM_ACROSS] = lam_along, lam_across
    fs[k, INV_A2] = 1.0 / (par[CLAIM_SCALE2] * lam_along)
    fs[k, INV_B2] = 1.0 / (par[CLAIM_SCALE2] * lam_across)


@nb.njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _seed(ids, fs, ist, ctl, k, t, ex, ey, e_pos, e_sup, par):
    """A new cluster in slot k at the event (px), still, isotropic, masses of one event."""
    ids[k] = ctl[NEXT_ID]
    ctl[NEXT_ID] += 1
    fs[k, :] = 0.0
    fs[k, X], fs[k, Y] = ex, ey
    fs[k, CXX] = fs[k, CYY] = par[LAM0]
    fs[k, HX] = 1.0
    fs[k, POS_MASS] = fs[k, BIRTH_WEIGHT] = e_pos
    fs[k, SUP_MASS] = e_sup
    ist[k, LAST_T] = ist[k, BIRTH_T] = t
    ist[k, N_EVENTS] = 1
    _update_shape(fs, k, par)


@nb.njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _absorb(fs, ist, k, t, ex, ey, e_pos, e_sup, par):
    """Slot k takes the event (px) at t (µs): position, velocity, moments, shape, masses."""
    dt_s = (t - ist[k, LAST_T]) * 1e-6
    px, py = _predicted(fs, ist, k, t)
    fs[k, POS_MASS] += e_pos
    alpha = e_pos / fs[k, POS_MASS]
    rx, ry = ex - px, ey - py
    x, y = px + alpha * rx, py + alpha * ry
    # velocity: first-order low-pass (τ_v, bilinear form) of the position's motion (x − x_before) / dt,
    # weighted by the maturity 1 − e^(−age/τ_pos): a young cluster's mean moves to its events, not with them
    gain = (1.0 - fs[k, BIRTH_WEIGHT] / e_pos) / (par[TAU_VEL_S] + 0.5 * dt_s)
    fs[k, VX] += alpha * rx * gain
    fs[k, VY] += alpha * ry * gain
    dx, dy = ex - x, ey - y
    fs[k, CXX] += alpha * (dx * dx - fs[k, CXX])
    fs[k, CXY] += alpha * (dx * dy - fs[k, CXY])
    fs[k, CYY] += alpha * (dy * dy - fs[k, CYY])
    fs[k, X], fs[k, Y] = x, y
    fs[k, SUP_MASS] += e_sup
    ist[k, LAST_T] = t
    ist[k, N_EVENTS] += 1
    _update_shape(fs, k, par)


@nb.njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _merge(ids, fs, ist, ctl, keep, gone, t, par):
    """Slot ``gone`` joins ``keep`` at t: position-mass-weighted means and moments, summed masses."""
    kx, ky = _predicted(fs, ist, keep, t)
    gx, gy = _predicted(fs, ist, gone, t)
    wk, wg = fs[keep, POS_MASS], fs[gone, POS_MASS]
    fk, fg = wk / (wk + wg), wg / (wk + wg)
    dx, dy = gx - kx, gy - ky
    fs[keep, X], fs[keep, Y] = kx + fg * dx, ky + fg * dy
    fs[keep, VX] = fk * fs[keep, VX] + fg * fs[gone, VX]
    fs[keep, VY] = fk * fs[keep, VY] + fg * fs[gone, VY]
    fs[keep, CXX] = fk * fs[keep, CXX] + fg * fs[gone, CXX] + fk * fg * dx * dx
    fs[keep, CXY] = fk * fs[keep, CXY] + fg * fs[gone, CXY] + fk * fg * dx * dy
    fs[keep, CYY] = fk * fs[keep, CYY] + fg * fs[gone, CYY] + fk * fg * dy * dy
    fs[keep, POS_MASS] = wk + wg
    fs[keep, SUP_MASS] += fs[gone, SUP_MASS]
    ist[keep, LAST_T] = t
    ist[keep, N_EVENTS] += ist[gone, N_EVENTS]
    ids[gone] = -1
    if ctl[TRACKED] == gone:
        ctl[TRACKED] = keep
    _update_shape(fs, keep, par)


@nb.njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _velocities_differ(fs, u, j, supported_mass, par):
    """True when both are supported and moving and their headings differ by more than the merge angle."""
    if fs[u, SUP_MASS] < supported_mass or fs[j, SUP_MASS] < supported_mass:
        return False
    su = fs[u, VX] ** 2 + fs[u, VY] ** 2
    sj = fs[j, VX] ** 2 + fs[j, VY] ** 2
    if su < par[MIN_SPEED2] or sj < par[MIN_SPEED2]:
        return False
    return fs[u, VX] * fs[j, VX] + fs[u, VY] * fs[j, VY] < par[MERGE_COS] * math.sqrt(su * sj)


@nb.njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _merge_overlapping(ids, fs, ist, ctl, u, t, e_sup, par):
    """Merge slot u with every live cluster that overlaps it; return the surviving slot.

    Two clusters overlap when the centre of one lies inside the other's claim ellipse (an event
    there would be claimed by the other). The more supported one keeps its id (ties: the lower id).
    """
    expire_mass, supported_mass = par[EXPIRE] * e_sup, par[THRESHOLD] * e_sup
    for j in range(ids.shape[0]):
        if j == u or ids[j] < 0 or fs[j, SUP_MASS] < expire_mass:
            continue
        jx, jy = _predicted(fs, ist, j, t)
        dx, dy = jx - fs[u, X], jy - fs[u, Y]
        if dx * dx + dy * dy >= par[CLAIM_SCALE2] * max(fs[u, LAM_ALONG], fs[j, LAM_ALONG]):
            continue
        if _claim_form(fs, u, dx, dy) >= 1.0 and _claim_form(fs, j, dx, dy) >= 1.0:
            continue
        if _velocities_differ(fs, u, j, supported_mass, par):
            continue
        stronger_u = fs[u, SUP_MASS] > fs[j, SUP_MASS] or (fs[u, SUP_MASS] == fs[j, SUP_MASS] and ids[u] < ids[j])
        keep, gone = (u, j) if stronger_u else (j, u)
        _merge(ids, fs, ist, ctl, keep, gone, t, par)
        u = keep
    return u
