"""Numba kernels of :mod:`evservo.pipeline.clusters` (state arrays in, state arrays updated).

State layout (C = 3 classes, K = max_clusters per class):
``ids[c, k]`` int32 cluster id or −1 (free slot); ``fs[0|1|2, c, k]`` t_mean (µs), cx, cy (px);
``ist[0|1|2|3, c, k]`` count, n_on_off, n_off_on, last_t (µs); ``label_map``/``slot_map``
``[c, y, x]`` id and slot of the cluster that last claimed the pixel. Member window of the
member class: ring buffer ``wb_t``, ``wb_xyg[0|1|2]`` (x, y, group 0 ON→OFF / 1 OFF→ON),
``wb_slot`` (−1 once its cluster is gone), ``wring`` (head, size); per slot ``win_count``
and histograms ``hist_x[k, g, x]``, ``hist_y[k, g, y]``.
"""

from __future__ import annotations

import numba as nb
import numpy as np

COUNT, N_ON_OFF, N_OFF_ON, LAST_T = 0, 1, 2, 3
T_MEAN, CX, CY = 0, 1, 2
MERGE_CHECK_ALWAYS_UNTIL = 8
"""A cluster checks for merges after each of its first 8 members ..."""
MERGE_CHECK_EVERY = 8
"""... and after every 8th member from then on (its centre then moves < 8·r/min(n, memory) between checks)."""
NEIGHBOURS = ((0, 0), (-1, 0), (1, 0), (0, -1), (0, 1))
"""Label-map candidates, in order: the pixel itself, then its left, right, upper and lower neighbours."""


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
def _retarget_members(old, new, wb_slot, wring):
    """Members of slot ``old`` in the window now belong to ``new`` (−1: to no cluster)."""
    mask = wb_slot.shape[0] - 1
    for j in range(wring[1]):
        k = (wring[0] + j) & mask
        if wb_slot[k] == old:
            wb_slot[k] = new


@nb.njit(cache=True, nogil=True)
def _new_slot(c, ids, ist, is_member_class, win_count, hist_x, hist_y, wb_slot, wring):
    """A slot for a new cluster: a free one, else the least recently updated (ties: lower id)."""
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
    if is_member_class and win_count[best] > 0:
        _retarget_members(best, -1, wb_slot, wring)
        win_count[best] = 0
        hist_x[best] = 0
        hist_y[best] = 0
    return best


@nb.njit(cache=True, nogil=True)
def _merge(c, keep, gone, ids, fs, ist, is_member_class, win_count, hist_x, hist_y, wb_slot, wring):
    """Merge cluster slot ``gone`` into ``keep`` (count-weighted means); free ``gone``."""
    nk = ist[COUNT, c, keep]
    ng = ist[COUNT, c, gone]
    w = ng / (nk + ng)
    for f in range(3):
        fs[f, c, keep] += w * (fs[f, c, gone] - fs[f, c, keep])
    for f in range(3):
        ist[f, c, keep] += ist[f, c, gone]
    ist[LAST_T, c, keep] = max(ist[LAST_T, c, keep], ist[LAST_T, c, gone])
    ids[c, gone] = -1
    if is_member_class and win_count[gone] > 0:
        _retarget_members(gone, keep, wb_slot, wring)
        win_count[keep] += win_count[gone]
        hist_x[keep] += hist_x[gone]
        hist_y[keep] += hist_y[gone]
        win_count[gone] = 0
        hist_x[gone] = 0
        hist_y[gone] = 0


@nb.njit(cache=True, nogil=True)
def cluster_packet(
    tr,
    classes,
    out_id,
    ids,
    fs,
    ist,
    label_map,
    slot_map,
    next_id,
    win_count,
    hist_x,
    hist_y,
    wb_t,
    wb_xyg,
    wb_slot,
    wring,
    eps,
    r,
    lifetime,
    memory,
    member_class,
):
    """Assign each transition of a packet to a cluster of its class; write ids to ``out_id``."""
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
            slot = _new_slot(c, ids, ist, is_mc, win_count, hist_x, hist_y, wb_slot, wring)
            ids[c, slot] = next_id[0]
            next_id[0] += 1
            for f in range(4):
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
                    _merge(c, s, slot, ids, fs, ist, is_mc, win_count, hist_x, hist_y, wb_slot, wring)
                    slot = s
                else:
                    _merge(c, slot, s, ids, fs, ist, is_mc, win_count, hist_x, hist_y, wb_slot, wring)
        label_map[c, iy, ix] = ids[c, slot]
        slot_map[c, iy, ix] = slot
        out_id[i] = ids[c, slot]
        if is_mc:
            g = 0 if neg else 1
            k = (wring[0] + wring[1]) & mask
            wb_t[k] = ti
            wb_xyg[0, k] = ix
            wb_xyg[1, k] = iy
            wb_xyg[2, k] = g
            wb_slot[k] = slot
            wring[1] += 1
            win_count[slot] += 1
            hist_x[slot, g, ix] += 1
            hist_y[slot, g, iy] += 1


@nb.njit(cache=True, nogil=True)
def drop_old_members(cutoff, win_count, hist_x, hist_y, wb_t, wb_xyg, wb_slot, wring):
    """Remove member-window entries with ``t ≤ cutoff`` from their clusters' histograms."""
    mask = wb_t.shape[0] - 1
    head = wring[0]
    size = wring[1]
    while size > 0 and wb_t[head] <= cutoff:
        s = wb_slot[head]
        if s >= 0:
            g = wb_xyg[2, head]
            win_count[s] -= 1
            hist_x[s, g, wb_xyg[0, head]] -= 1
            hist_y[s, g, wb_xyg[1, head]] -= 1
        head = (head + 1) & mask
        size -= 1
    wring[0] = head
    wring[1] = size


@nb.njit(cache=True, nogil=True)
def collect_live(now, lifetime, ids, fs, ist, out):
    """Write the clusters live at ``now`` into ``out`` (CLUSTER_DTYPE), sorted by id; return their number."""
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
