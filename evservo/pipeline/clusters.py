"""Clusters of transitions within each speed class (paper equations 2–4).

A transition of class c joins a live cluster of class c when

- ``|τ − t_mean| < eps_us``                        (equation 3), and
- ``sqrt((x − cx)² + (y − cy)²) < r_px``           (equation 4, read as a distance in
  pixels; the paper writes the squared distance against r, which would make r an area).

Candidates, in order: the clusters that last claimed the transition's pixel or one of
its 4 neighbours in this class (the per-pixel label map, the paper's "3-D array" and its
neighbourhood look-up, O(1)); the first of them that accepts is joined. If none does,
the nearest accepting live cluster of the class (a scan); otherwise the transition
starts a new cluster. Means of t, x, y are running means with weight
``1 / min(n, memory)`` (equation 2 until ``memory`` members, an exponential moving
average after). A cluster is *live* at time t while ``t − last_t ≤ lifetime_us``.
Merging: after an update, a live cluster of the same class whose centre is within
``r_px`` **and** whose mean time is within ``eps_us`` merges with the updated one
(count-weighted means, summed counts, the older id survives); the time condition keeps
ε meaningful — without it, a transition rejected by equation 3 would start a cluster
that merges straight back. The check runs after each of a cluster's first 8 members and
after every 8th one from then on (its centre moves less than ``8 r / min(n, memory)``
in between), which keeps its cost off the per-transition path of large clusters.
At most ``max_clusters`` per class: a new cluster takes a free slot, else the slot of
the least recently updated cluster (an expired one first, since it is the oldest).

Ids are unique and increase over the life of the tracker (never reused). The output
id of a transition is the cluster it belongs to right after its own update (after any
merge it caused); a later merge may retire that id. For one class (the tracked class of
the features) each cluster also keeps its members of the recent window as per-group
histograms of x and y, from which the AVF takes exact medians (see ``features.py``).
Everything is a function of the transition sequence only, not of packet boundaries.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..events import SensorSize
from . import _cluster_kernels as K
from .classify import N_CLASSES
from .config import ClusterConfig
from .transitions import TRANSITION_DTYPE

CLUSTER_DTYPE = np.dtype(
    [
        ("id", "<i4"),
        ("cls", "u1"),
        ("t_mean_us", "<f8"),
        ("x", "<f8"),
        ("y", "<f8"),
        ("count", "<i8"),
        ("n_on_off", "<i8"),
        ("n_off_on", "<i8"),
        ("last_t_us", "<i8"),
    ]
)
"""A live cluster: id, class, mean time (µs), centre x, y (px), members, ON→OFF and OFF→ON members, last update (µs)."""


class WindowMembers(NamedTuple):
    """Per-slot recent members of the member class (views into the tracker's state, not copies).

    ``hist_x[slot, g, x]``/``hist_y[slot, g, y]`` count the members in the window with
    group g (0 ON→OFF, 1 OFF→ON) at column x / row y; ``count[slot]`` is their total.
    The same members one by one, for moments the histograms cannot give (the AVF's axis
    confidence needs the x–y covariance): the ring ``ring_xyg[X|Y|GROUP, k]``, its slots
    ``ring_slot[k]`` (−1 once the cluster is gone) and ``ring_state`` (oldest entry, count).
    """

    ids: np.ndarray
    last_t_us: np.ndarray
    count: np.ndarray
    hist_x: np.ndarray
    hist_y: np.ndarray
    lifetime_us: int
    ring_xyg: np.ndarray
    ring_slot: np.ndarray
    ring_state: np.ndarray


class ClusterTracker:
    """Clusters per class over a transition stream, fed packet by packet in time order.

    ``member_class`` and ``member_window_us`` choose the class whose clusters keep their
    recent members for the features (``FeatureConfig.tracked_class`` and ``window_us``);
    ``first_id`` is the id of the first cluster (to continue the ids of an earlier tracker).
    """

    def __init__(
        self,
        cfg: ClusterConfig,
        sensor_size: SensorSize,
        member_class: int = 1,
        member_window_us: int = 50_000,
        window_capacity: int = 1 << 15,
        first_id: int = 0,
    ) -> None:
        self.sensor_size = sensor_size
        self._cfg = cfg
        self._member_class = int(member_class)
        self._member_window_us = int(member_window_us)
        self._allocate(window_capacity)
        self._state.next_id[0] = int(first_id)

    # -- state -----------------------------------------------------------------
    def _allocate(self, window_capacity: int) -> None:
        window_capacity = 1 << max(int(window_capacity) - 1, 1).bit_length()  # a power of two
        k, (h, w) = self._cfg.max_clusters, self.sensor_size.shape
        self._state = K.ClusterState(
            ids=np.full((N_CLASSES, k), -1, dtype=np.int32),
            fs=np.zeros((3, N_CLASSES, k), dtype=np.float64),  # T_MEAN, CX, CY
            ist=np.zeros((4, N_CLASSES, k), dtype=np.int64),  # COUNT, N_ON_OFF, N_OFF_ON, LAST_T
            label_map=np.full((N_CLASSES, h, w), -1, dtype=np.int32),
            slot_map=np.zeros((N_CLASSES, h, w), dtype=np.int32),
            next_id=np.zeros(1, dtype=np.int64),
        )
        self._members = K.MemberWindow(
            win_count=np.zeros(k, dtype=np.int64),
            hist_x=np.zeros((k, 2, w), dtype=np.int32),  # [slot, ON_OFF | OFF_ON, x]
            hist_y=np.zeros((k, 2, h), dtype=np.int32),
            wb_t=np.zeros(window_capacity, dtype=np.int64),
            wb_xyg=np.zeros((3, window_capacity), dtype=np.int32),  # X, Y, GROUP
            wb_slot=np.zeros(window_capacity, dtype=np.int32),
            wring=np.zeros(2, dtype=np.int64),  # HEAD, SIZE
        )

    def reset(self) -> None:
        """Forget all clusters and the label map; ids keep increasing (never reused)."""
        next_id = int(self._state.next_id[0])
        self._allocate(self._members.wb_t.shape[0])
        self._state.next_id[0] = next_id

    def _reset_members(self) -> None:
        m = self._members
        m.win_count.fill(0)
        m.hist_x.fill(0)
        m.hist_y.fill(0)
        m.wring[:] = 0

    def reconfigure(
        self, cfg: ClusterConfig, member_class: int | None = None, member_window_us: int | None = None
    ) -> None:
        """New tolerances apply to the next transitions; a new ``max_clusters`` resets the clusters;
        a new member class empties the member windows (they refill within one window)."""
        old = self._cfg
        self._cfg = cfg
        if cfg.max_clusters != old.max_clusters:
            self.reset()
        if member_class is not None and int(member_class) != self._member_class:
            self._member_class = int(member_class)
            self._reset_members()
        if member_window_us is not None:
            self._member_window_us = int(member_window_us)

    @property
    def config(self) -> ClusterConfig:
        return self._cfg

    @property
    def member_class(self) -> int:
        return self._member_class

    @property
    def label_map(self) -> np.ndarray:
        """(3, height, width) int32: per class, the id of the cluster that last claimed each pixel (−1 none)."""
        return self._state.label_map

    @property
    def next_id(self) -> int:
        """The id the next new cluster will get (= number of clusters ever created)."""
        return int(self._state.next_id[0])

    # -- processing --------------------------------------------------------------
    def _ensure_window_capacity(self, extra: int) -> None:
        m = self._members
        size, cap = int(m.wring[K.SIZE]), m.wb_t.shape[0]
        if size + extra <= cap:
            return
        new_cap = 1 << (size + extra - 1).bit_length()
        order = (int(m.wring[K.HEAD]) + np.arange(size)) % cap
        wb_t = np.zeros(new_cap, dtype=np.int64)
        wb_xyg = np.zeros((3, new_cap), dtype=np.int32)
        wb_slot = np.zeros(new_cap, dtype=np.int32)
        wb_t[:size], wb_xyg[:, :size], wb_slot[:size] = m.wb_t[order], m.wb_xyg[:, order], m.wb_slot[order]
        m.wring[K.HEAD] = 0
        self._members = m._replace(wb_t=wb_t, wb_xyg=wb_xyg, wb_slot=wb_slot)

    def process(self, transitions: np.ndarray, classes: np.ndarray, validated: bool = False) -> np.ndarray:
        """Cluster a packet of transitions (with their classes); return each one's cluster id (int32).

        ``transitions`` (TRANSITION_DTYPE, time-sorted) and ``classes`` (uint8, 0..2) are checked
        unless the caller says they come from the pipeline's own stages (``validated=True``).
        """
        if not validated:
            self._check(transitions, classes)
        n = transitions.shape[0]
        out = np.empty(n, dtype=np.int32)
        if n == 0:
            return out
        self._ensure_window_capacity(n)
        c = self._cfg
        params = K.ClusterParams(int(c.eps_us), float(c.r_px), int(c.lifetime_us), int(c.memory), self._member_class)
        K.cluster_packet(transitions, classes, out, *self._state, *self._members, *params)  # field by field: fast
        return out

    def _check(self, transitions: np.ndarray, classes: np.ndarray) -> None:
        if not isinstance(transitions, np.ndarray) or transitions.dtype != TRANSITION_DTYPE or transitions.ndim != 1:
            raise ValueError(
                f"transitions must be a 1-D array of TRANSITION_DTYPE {TRANSITION_DTYPE.descr}, "
                f"got {getattr(transitions, 'dtype', type(transitions).__name__)}"
            )
        if not isinstance(classes, np.ndarray) or classes.dtype != np.uint8 or classes.shape != transitions.shape:
            raise ValueError(
                "classes must be a uint8 array with one class (0 fast, 1 band, 2 slow) per transition, "
                f"got {getattr(classes, 'dtype', type(classes).__name__)} of shape {np.shape(classes)}"
            )
        if transitions.size == 0:
            return
        w, h = self.sensor_size.width, self.sensor_size.height
        if classes.max() >= N_CLASSES:
            raise ValueError(f"classes must be 0, 1 or 2, got {int(classes.max())}")
        if transitions["x"].max() >= w or transitions["y"].max() >= h:
            raise ValueError(f"transition x must be in 0..{w - 1} and y in 0..{h - 1} for a {w}×{h} sensor")
        if np.any(np.diff(transitions["t"]) < 0):
            raise ValueError("transitions must be sorted by time 't'")

    def advance(self, now_us: int) -> None:
        """Drop members older than the member window from the per-cluster member histograms."""
        K.drop_old_members(np.int64(now_us - self._member_window_us), *self._members)

    def live_clusters(self, now_us: int) -> np.ndarray:
        """Clusters live at ``now_us`` (``now − last_t ≤ lifetime_us``) as :data:`CLUSTER_DTYPE`, sorted by id."""
        out = np.empty(self._state.ids.size, dtype=CLUSTER_DTYPE)
        n = K.collect_live(np.int64(now_us), np.int64(self._cfg.lifetime_us), out, *self._state)
        return out[:n]

    def window_members(self) -> WindowMembers:
        """Recent members of the member class's clusters (for the AVF)."""
        mc, state, m = self._member_class, self._state, self._members
        return WindowMembers(
            state.ids[mc],
            state.ist[K.LAST_T, mc],
            m.win_count,
            m.hist_x,
            m.hist_y,
            int(self._cfg.lifetime_us),
            m.wb_xyg,
            m.wb_slot,
            m.wring,
        )
