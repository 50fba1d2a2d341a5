"""Rolling histogram of transition times Δt, its dominant time τ_b and a flatness flag.

The histogram counts the transitions whose time ``t`` lies in the window
``(now − window_us, now]`` (``now`` = end of the latest packet, µs). Bins are
log-spaced: ``bins`` of them between ``min_dt_us`` and ``max_dt_us`` (edges from
:func:`histogram_edges_us`); bin ``i`` holds ``edges[i] ≤ Δt < edges[i+1]``, the last
bin also ``Δt = max_dt_us``. Transitions outside the range are kept in the window
(so a change of range re-bins them) but counted in no bin.

Flatness (stage 1 and the switch to stage 3 use it; paper Fig. 8): with ``n`` the
in-range transitions in the window and ``peak`` the largest bin count, the histogram
is *flat* when ``n < min_count`` (or ``n = 0``) or when ``peak < peak_ratio · n / bins``,
i.e. the peak bin holds less than ``peak_ratio`` times its share under a uniform
spread over all bins. (The rule "peak < ratio × mean of the *occupied* bins" is not
used: it is ill-posed, because a sharper peak occupies fewer bins and so looks flatter —
a histogram with a single occupied bin would always be judged flat.) When not flat,
τ_b is the geometric centre ``sqrt(edges[i]·edges[i+1])`` of the peak bin (the first
one on ties).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np

from .config import HistogramConfig


def histogram_edges_us(cfg: HistogramConfig) -> np.ndarray:
    """The ``bins + 1`` log-spaced bin edges (µs, float64) from ``min_dt_us`` to ``max_dt_us``."""
    return np.geomspace(cfg.min_dt_us, cfg.max_dt_us, cfg.bins + 1)


@nb.njit(cache=True, nogil=True)
def _bin_of(dt, edges, inv_log_step):
    """Bin index of ``dt`` for log-spaced ``edges``, −1 outside ``[edges[0], edges[-1]]``.

    The logarithm gives the bin; one comparison with each neighbouring edge corrects a
    rounding error, so the result agrees with ``edges`` exactly.
    """
    nbins = edges.shape[0] - 1
    if dt < edges[0] or dt > edges[nbins]:
        return -1
    b = int(np.log(dt / edges[0]) * inv_log_step)
    b = min(max(b, 0), nbins - 1)
    if dt < edges[b]:
        b -= 1
    elif b + 1 < nbins and dt >= edges[b + 1]:
        b += 1
    return b


@nb.njit(cache=True, nogil=True)
def _update(tr, edges, inv_log_step, buf_t, buf_dt, buf_bin, ring, counts, now, window):
    """Append transitions to the ring buffer, drop those at or before ``now − window``.

    The buffer's length is a power of two, so ``& mask`` wraps the ring indices.
    """
    mask = buf_t.shape[0] - 1
    head = ring[0]
    size = ring[1]
    for i in range(tr.shape[0]):
        rec = tr[i]
        b = _bin_of(rec.dt, edges, inv_log_step)
        k = (head + size) & mask
        buf_t[k] = rec.t
        buf_dt[k] = rec.dt
        buf_bin[k] = b
        size += 1
        if b >= 0:
            counts[b] += 1
    cutoff = now - window
    while size > 0 and buf_t[head] <= cutoff:
        b = buf_bin[head]
        if b >= 0:
            counts[b] -= 1
        head = (head + 1) & mask
        size -= 1
    ring[0] = head
    ring[1] = size
    n = 0
    peak_bin = 0
    for b in range(counts.shape[0]):
        n += counts[b]
        if counts[b] > counts[peak_bin]:
            peak_bin = b
    return n, peak_bin


@nb.njit(cache=True, nogil=True)
def _rebin(edges, inv_log_step, buf_dt, buf_bin, ring, counts):
    cap = buf_dt.shape[0]
    counts[:] = 0
    for j in range(ring[1]):
        k = (ring[0] + j) % cap
        b = _bin_of(buf_dt[k], edges, inv_log_step)
        buf_bin[k] = b
        if b >= 0:
            counts[b] += 1


@dataclass(frozen=True)
class HistogramSnapshot:
    """The histogram at ``t_us``: counts per bin, edges (µs), dominant Δt τ_b (µs, None when flat), flatness."""

    t_us: int
    counts: np.ndarray
    edges_us: np.ndarray
    dominant_dt_us: float | None
    flat: bool
    n_in_range: int

    @property
    def tau_b_us(self) -> float | None:
        """The paper's name for :attr:`dominant_dt_us`."""
        return self.dominant_dt_us


def judge_histogram(counts: np.ndarray, edges_us: np.ndarray, cfg: HistogramConfig) -> tuple[float | None, bool]:
    """``(τ_b in µs or None, flat)`` of a histogram by the rule in the module docstring."""
    return _judge(int(counts.sum()), int(np.argmax(counts)), counts, edges_us, cfg)


def _judge(n: int, peak_bin: int, counts, edges_us, cfg: HistogramConfig) -> tuple[float | None, bool]:
    peak = int(counts[peak_bin])
    flat = n == 0 or n < cfg.min_count or peak * counts.shape[0] < cfg.peak_ratio * n
    if flat:
        return None, True
    return float(np.sqrt(edges_us[peak_bin] * edges_us[peak_bin + 1])), False


class DtHistogram:
    """Rolling Δt histogram over the last ``window_us`` of transitions (state across packets)."""

    def __init__(self, cfg: HistogramConfig, capacity: int = 1 << 16) -> None:
        capacity = 1 << max(int(capacity) - 1, 1).bit_length()  # a power of two
        self._cfg = cfg
        self._set_edges(cfg)
        self._counts = np.zeros(cfg.bins, dtype=np.int64)
        self._buf_t = np.zeros(capacity, dtype=np.int64)
        self._buf_dt = np.zeros(capacity, dtype=np.int64)
        self._buf_bin = np.zeros(capacity, dtype=np.int32)
        self._ring = np.zeros(2, dtype=np.int64)  # head, size
        self._last: HistogramSnapshot | None = None

    def _set_edges(self, cfg: HistogramConfig) -> None:
        self._edges = histogram_edges_us(cfg)
        self._edges.setflags(write=False)
        self._inv_log_step = float(cfg.bins / np.log(cfg.max_dt_us / cfg.min_dt_us))

    @property
    def config(self) -> HistogramConfig:
        return self._cfg

    @property
    def edges_us(self) -> np.ndarray:
        """Bin edges in µs (read-only view)."""
        return self._edges

    @property
    def last(self) -> HistogramSnapshot | None:
        """The snapshot of the latest :meth:`update` (None before the first)."""
        return self._last

    @property
    def dominant_dt_us(self) -> float | None:
        """τ_b of the latest update (µs), None when the histogram is flat or before the first update."""
        return None if self._last is None else self._last.dominant_dt_us

    @property
    def flat(self) -> bool:
        """Flatness at the latest update (True before the first)."""
        return True if self._last is None else self._last.flat

    def reset(self) -> None:
        """Empty the window."""
        self._counts.fill(0)
        self._ring[:] = 0
        self._last = None

    def reconfigure(self, cfg: HistogramConfig) -> None:
        """Take new bins, range or window; the transitions already in the window are re-binned.

        A longer window fills up as new transitions arrive (older ones were already dropped).
        """
        if cfg == self._cfg:
            return
        self._cfg = cfg
        if (cfg.bins, cfg.min_dt_us, cfg.max_dt_us) != (self._edges.shape[0] - 1, self._edges[0], self._edges[-1]):
            self._set_edges(cfg)
            self._counts = np.zeros(cfg.bins, dtype=np.int64)
            _rebin(self._edges, self._inv_log_step, self._buf_dt, self._buf_bin, self._ring, self._counts)

    def _ensure_capacity(self, extra: int) -> None:
        size = int(self._ring[1])
        cap = self._buf_t.shape[0]
        if size + extra <= cap:
            return
        new_cap = 1 << (size + extra - 1).bit_length()
        order = (int(self._ring[0]) + np.arange(size)) % cap
        for name in ("_buf_t", "_buf_dt", "_buf_bin"):
            old = getattr(self, name)
            new = np.zeros(new_cap, dtype=old.dtype)
            new[:size] = old[order]
            setattr(self, name, new)
        self._ring[0] = 0

    def update(self, transitions: np.ndarray, now_us: int) -> HistogramSnapshot:
        """Add a packet's transitions, slide the window to end at ``now_us``, return the snapshot."""
        self._ensure_capacity(transitions.shape[0])
        n, peak_bin = _update(
            transitions,
            self._edges,
            self._inv_log_step,
            self._buf_t,
            self._buf_dt,
            self._buf_bin,
            self._ring,
            self._counts,
            np.int64(now_us),
            np.int64(self._cfg.window_us),
        )
        counts = self._counts.copy()
        tau_b, flat = _judge(n, peak_bin, counts, self._edges, self._cfg)
        self._last = HistogramSnapshot(int(now_us), counts, self._edges, tau_b, flat, n)
        return self._last
