"""Numba kernels of :mod:`evservo.pipeline.clusters` (state arrays in, state arrays updated).

The kernels take three named tuples (C = 3 classes, K = max_clusters per class):

- :class:`ClusterState`: ``ids[c, k]`` int32 cluster id or −1 (free slot); ``fs[T_MEAN|CX|CY, c,
  k]`` mean time (µs) and centre (px); ``ist[COUNT|N_ON_OFF|N_OFF_ON|LAST_T, c, k]`` members,
  ON→OFF and OFF→ON members, last update (µs); ``label_map``/``slot_map`` ``[c, y, x]`` id and slot
  of the cluster that last claimed the pixel; ``next_id`` (1,) the id of the next new cluster.
- :class:`MemberWindow`, the recent members of the member class: a ring buffer ``wb_t`` (µs),
  ``wb_xyg[X|Y|GROUP]`` (column, row, group :data:`ON_OFF` or :data:`OFF_ON`), ``wb_slot`` (−1
  once its cluster is gone), ``wring[HEAD|SIZE]``; per slot ``win_count`` and histograms
  ``hist_x[k, g, x]``, ``hist_y[k, g, y]``.
- :class:`ClusterParams`: the tolerances of :class:`~evservo.pipeline.config.ClusterConfig` and the
  member class.

Python hands them over field by field (``*state, *members, *params``) and the kernels name them
again on their first line (``ClusterState(*fields[:STATE_END])``, free in compiled code): numba's
dispatcher types each array argument in C but a named tuple in Python, which cost about 20 µs a
packet here (twice the clustering of a 1 ms packet).
"""

from __future__ import annotations

from typing import NamedTuple

import numba as nb
import numpy as np

COUNT, N_ON_OFF, N_OFF_ON, LAST_T = 0, 1, 2, 3
"""Rows of :attr:`ClusterState.ist` (int64)."""
T_MEAN, CX, CY = 0, 1, 2
"""Rows of :attr:`ClusterState.fs` (float64)."""
X, Y, GROUP = 0, 1, 2
"""Rows of :attr:`MemberWindow.wb_xyg`."""
ON_OFF, OFF_ON = 0, 1
"""A member's group (``wb_xyg[GROUP]``, the middle index of the histograms): an ON→OFF or an OFF→ON transition."""
HEAD, SIZE = 0, 1
"""Entries of :attr:`MemberWindow.wring`: the ring's oldest entry and how many it holds."""
MERGE_CHECK_ALWAYS_UNTIL = 8
"""A cluster checks for merges after each of its first 8 members ..."""
MERGE_CHECK_EVERY = 8
"""... and after every 8th member from then on (its centre then moves < 8·r/min(n, memory) between checks)."""
NEIGHBOURS = ((0, 0), (-1, 0), (1, 0), (0, -1), (0, 1))
"""Label-map candidates, in order: the pixel itself, then its left, right, upper and lower neighbours."""


class ClusterState(NamedTuple):
    """The clusters of every class and the label map (see the module docstring)."""

    ids: np.ndarray
    fs: np.ndarray
    ist: np.ndarray
    label_map: np.ndarray
    slot_map: np.ndarray
    next_id: np.ndarray


class MemberWindow(NamedTuple):
    """The member class's recent members, per slot and as a ring buffer (see the module docstring)."""

    win_count: np.ndarray
    hist_x: np.ndarray
    hist_y: np.ndarray
    wb_t: np.ndarray
    wb_xyg: np.ndarray
    wb_slot: np.ndarray
    wring: np.ndarray


class ClusterParams(NamedTuple):
    """``eps_us`` (eq. 3), ``r_px`` (eq. 4), ``lifetime_us``, ``memory`` (the running means' weight
    ``1 / min(n, memory)``) and ``member_class`` (the class whose members are kept)."""

    eps_us: int
    r_px: float
    lifetime_us: int
    memory: int
    member_class: int


STATE_END = len(ClusterState._fields)
MEMBERS_END = STATE_END + len(MemberWindow._fields)
PARAMS_END = MEMBERS_END + len(ClusterParams._fields)
"""Where each tuple's fields end in :func:`cluster_packet`'s ``fields``: state, members, params."""


@nb.njit(cache=True, nogil=True, inline="always")
def _accepts(fs, ist, c, s, t, x, y, eps, r2, lifetime):
    """Squared distance if live cluster (c, s) accepts the transition (eqs. 3, 4), else −1."""
    if t - ist[LAST_T, c, s] > lifetime:
        return -1.0
    if abs(t - fs[T_MEAN, c, s]) >= eps:
        return -1.0
    dx = x - fs[CX, c, s]
    dy = y - fs[CY, c, s]
    d2 = dx * dx + dy * dy
    return d2 if d2 < r2 else -1.0


@nb.njit(cache=True, nogil=True)
def _retarget_members(old, new, members):
    """Members of slot ``old`` in the window now belong to ``new`` (−1: to no cluster)."""
    wb_slot, wring = members.wb_slot, members.wring
    mask = wb_slot.shape[0] - 1
    for j in range(wring[SIZE]):
        k = (wring[HEAD] + j) & mask
        if wb_slot[k] == old:
            wb_slot[k] = new


@nb.njit(cache=True, nogil=True)
def _new_slot(c, state, is_member_class, members):
    """A slot for a new cluster: a free one, else the least recently updated (ties: lower id)."""
    ids, ist = state.ids, state.ist
    nk = ids.shape[1]
    for s in range(nk):
        if ids[c, s] < 0:
            return s
    best = 0
    for s in range(1, nk):
        if ist[LAST_T, c, s] < ist[LAST_T, c, best] or (
            ist[LAST_T, c, s] == ist[LAST_T, c, best] and ids[c, s] < ids[c, best]
        ):
            best = s
    if is_member_class and members.win_count[best] > 0:
        _retarget_members(best, -1, members)
        members.win_count[best] = 0
        members.hist_x[best] = 0
        members.hist_y[best] = 0
    return best


@nb.njit(cache=True, nogil=True)
def _merge(c, keep, gone, state, is_member_class, members):
    """Merge cluster slot ``gone`` into ``keep`` (count-weighted means); free ``gone``."""
    ids, fs, ist = state.ids, state.fs, state.ist
    win_count, hist_x, hist_y = members.win_count, members.hist_x, members.hist_y
    nk = ist[COUNT, c, keep]
    ng = ist[COUNT, c, gone]
    w = ng / (nk + ng)
    for f in (T_MEAN, CX, CY):
        fs[f, c, keep] += w * (fs[f, c, gone] - fs[f, c, keep])
    for f in (COUNT, N_ON_OFF, N_OFF_ON):
        ist[f, c, keep] += ist[f, c, gone]
    ist[LAST_T, c, keep] = max(ist[LAST_T, c, keep], ist[LAST_T, c, gone])
    ids[c, gone] = -1
    if is_member_class and win_count[gone] > 0:
        _retarget_members(gone, keep, members)
        win_count[keep] += win_count[gone]
        hist_x[keep] += hist_x[gone]
        hist_y[keep] += hist_y[gone]
        win_count[gone] = 0
        hist_x[gone] = 0
        hist_y[gone] = 0


@nb.njit(cache=True, nogil=True)
def cluster_packet(tr, classes, out_id, *fields):
    """Assign each transition of a packet (``tr``, TRANSITION_DTYPE, and ``classes``) to a cluster of
    its class, updating the :class:`ClusterState` and :class:`MemberWindow` under the
    :class:`ClusterParams` whose ``fields`` follow in turn; write each one's cluster id to ``out_id``."""
    state, members = ClusterState(*fields[:STATE_END]), MemberWindow(*fields[STATE_END:MEMBERS_END])
    params = ClusterParams(*fields[MEMBERS_END:PARAMS_END])
    ids, fs, ist, label_map, slot_map, next_id = state
    win_count, hist_x, hist_y, wb_t, wb_xyg, wb_slot, wring = members
    eps, r, lifetime, memory, member_class = params
    nk = ids.shape[1]
    height = label_map.shape[1]
    width = label_map.shape[2]
    r2 = r * r
    mask = wb_t.shape[0] - 1  # the member ring's length is a power of two
    for i in range(tr.shape[0]):
        rec = tr[i]
        c = np.int64(classes[i])
        ti = rec.t
        ix = np.int64(rec.x)
        iy = np.int64(rec.y)
        neg = rec.dp < 0
        xi = np.float64(ix)
        yi = np.float64(iy)
        is_mc = c == member_class
        # 1. the cluster that last claimed the pixel or a 4-neighbour (label map, O(1)),
        # 2. the nearest accepting live cluster of the class, 3. a new cluster
        slot = -1
        tried = -1
        for dx, dy in NEIGHBOURS:
            px = ix + dx
            py = iy + dy
            if px < 0 or py < 0 or px >= width or py >= height:
                continue
            lab = label_map[c, py, px]
            if lab < 0 or lab == tried:
                continue
            tried = lab
            s = slot_map[c, py, px]
            if ids[c, s] == lab and _accepts(fs, ist, c, s, ti, xi, yi, eps, r2, lifetime) >= 0.0:
                slot = s
                break
        if slot < 0:
            best_d2 = np.inf
            for s in range(nk):
                if ids[c, s] >= 0:
                    d2 = _accepts(fs, ist, c, s, ti, xi, yi, eps, r2, lifetime)
                    if d2 >= 0.0 and d2 < best_d2:
                        best_d2 = d2
                        slot = s
        if slot < 0:
            slot = _new_slot(c, state, is_mc, members)
            ids[c, slot] = next_id[0]
            next_id[0] += 1
            for f in (COUNT, N_ON_OFF, N_OFF_ON, LAST_T):
                ist[f, c, slot] = 0
        # join: running means with weight 1 / min(n, memory)
        n = ist[COUNT, c, slot] + 1
        ist[COUNT, c, slot] = n
        w = 1.0 / min(n, memory)
        fs[T_MEAN, c, slot] += w * (ti - fs[T_MEAN, c, slot])
        fs[CX, c, slot] += w * (xi - fs[CX, c, slot])
        fs[CY, c, slot] += w * (yi - fs[CY, c, slot])
        ist[LAST_T, c, slot] = ti
        ist[N_ON_OFF if neg else N_OFF_ON, c, slot] += 1
        # merge with live clusters of the class that are close in space and time
        check = n <= MERGE_CHECK_ALWAYS_UNTIL or n % MERGE_CHECK_EVERY == 0
        for s in range(nk if check else 0):
            if s == slot or ids[c, s] < 0 or ti - ist[LAST_T, c, s] > lifetime:
                continue
            if abs(fs[T_MEAN, c, s] - fs[T_MEAN, c, slot]) >= eps:
                continue
            dx = fs[CX, c, s] - fs[CX, c, slot]
            dy = fs[CY, c, s] - fs[CY, c, slot]
            if dx * dx + dy * dy < r2:
                if ids[c, s] < ids[c, slot]:
                    _merge(c, s, slot, state, is_mc, members)
                    slot = s
                else:
                    _merge(c, slot, s, state, is_mc, members)
        label_map[c, iy, ix] = ids[c, slot]
        slot_map[c, iy, ix] = slot
        out_id[i] = ids[c, slot]
        if is_mc:
            g = ON_OFF if neg else OFF_ON
            k = (wring[HEAD] + wring[SIZE]) & mask
            wb_t[k] = ti
            wb_xyg[X, k] = ix
            wb_xyg[Y, k] = iy
            wb_xyg[GROUP, k] = g
            wb_slot[k] = slot
            wring[SIZE] += 1
            win_count[slot] += 1
            hist_x[slot, g, ix] += 1
            hist_y[slot, g, iy] += 1


@nb.njit(cache=True, nogil=True)
def drop_old_members(cutoff, *members):
    """Remove the entries of the :class:`MemberWindow` whose fields are ``members`` with ``t ≤
    cutoff`` (µs) from their clusters' histograms."""
    win_count, hist_x, hist_y, wb_t, wb_xyg, wb_slot, wring = MemberWindow(*members)
    mask = wb_t.shape[0] - 1
    head = wring[HEAD]
    size = wring[SIZE]
    while size > 0 and wb_t[head] <= cutoff:
        s = wb_slot[head]
        if s >= 0:
            g = wb_xyg[GROUP, head]
            win_count[s] -= 1
            hist_x[s, g, wb_xyg[X, head]] -= 1
            hist_y[s, g, wb_xyg[Y, head]] -= 1
        head = (head + 1) & mask
        size -= 1
    wring[HEAD] = head
    wring[SIZE] = size


@nb.njit(cache=True, nogil=True)
def collect_live(now, lifetime, out, *state):
    """Write the clusters of the :class:`ClusterState` whose fields are ``state`` live at ``now`` (µs;
    last update within ``lifetime`` µs) into ``out`` (CLUSTER_DTYPE), sorted by id; return their number."""
    state = ClusterState(*state)
    ids, fs, ist = state.ids, state.fs, state.ist
    nc, nk = ids.shape
    flat_ids = np.empty(nc * nk, dtype=np.int64)
    where = np.empty(nc * nk, dtype=np.int64)
    m = 0
    for c in range(nc):
        for s in range(nk):
            if ids[c, s] >= 0 and now - ist[LAST_T, c, s] <= lifetime:
                flat_ids[m] = ids[c, s]
                where[m] = c * nk + s
                m += 1
    order = np.argsort(flat_ids[:m])
    for j in range(m):
        c = where[order[j]] // nk
        s = where[order[j]] % nk
        o = out[j]
        o.id = ids[c, s]
        o.cls = c
        o.t_mean_us = fs[T_MEAN, c, s]
        o.x = fs[CX, c, s]
        o.y = fs[CY, c, s]
        o.count = ist[COUNT, c, s]
        o.n_on_off = ist[N_ON_OFF, c, s]
        o.n_off_on = ist[N_OFF_ON, c, s]
        o.last_t_us = ist[LAST_T, c, s]
    return m
