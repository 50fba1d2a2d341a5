"""One statistics window of a replay: its packets gathered into counts, clusters and AVF.

:class:`WindowAccumulator` takes each packet's :class:`~evservo.pipeline.PipelineResult` and gives
the window's statistics (:meth:`~WindowAccumulator.stats`, JSON-ready: with the event tracker run,
``tracked_packets``, packets ending with a supported cluster, and ``tracked``, the last one) and, for the busiest
windows, an event image (:class:`WindowImage`). Used by :func:`evservo.runs.replay.replay`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..events import empty_events
from ..pipeline.classify import BAND
from ..pipeline.classify import CLASS_NAMES as CLASS_KEYS


@dataclass(frozen=True)
class WindowImage:
    """One window's filtered events as counts ``(2, height, width)`` (0 OFF, 1 ON) with its clusters and AVF."""

    index: int
    t_start_us: int
    counts: np.ndarray
    clusters: list
    avf: dict | None
    band_transitions: int


def avf_dict(avf) -> dict | None:
    """An AVF as a JSON-ready dict (pixels, rad, counts), or None."""
    if avf is None:
        return None
    return {
        "t_us": int(avf.t_us),
        "cluster_id": int(avf.cluster_id),
        "centre_px": [float(v) for v in avf.centre_px],
        "points_px": [[float(a), float(b)] for a, b in avf.points_px],
        "orientation_rad": float(avf.orientation_rad),
        "axis_length_px": float(avf.axis_length_px),
        "n_on_off": int(avf.n_on_off),
        "n_off_on": int(avf.n_off_on),
    }


def tracked_dict(tracked) -> dict | None:
    """The event tracker's tracked object (a :class:`~evservo.pipeline.TrackerResult` with a supported
    cluster) as a JSON-ready dict (µs, px, px/s, rad), or None."""
    if tracked is None or tracked.centre_px is None:
        return None
    return {
        "t_us": int(tracked.t_us),
        "tracked_id": int(tracked.tracked_id),
        "centre_px": [float(v) for v in tracked.centre_px],
        "velocity_px_s": [float(v) for v in tracked.velocity_px_s],
        "orientation_rad": float(tracked.orientation_rad),
        "axis_length_px": float(tracked.axis_length_px),
        "live_clusters": int(tracked.clusters.shape[0]),
    }


def clusters_list(clusters: np.ndarray) -> list:
    """Live clusters as JSON-ready dicts (px, µs)."""
    return [
        {
            "id": int(c["id"]),
            "cls": int(c["cls"]),
            "x": round(float(c["x"]), 3),
            "y": round(float(c["y"]), 3),
            "count": int(c["count"]),
            "t_mean_us": round(float(c["t_mean_us"]), 1),
        }
        for c in clusters
    ]


class WindowAccumulator:
    """Gathers the packets of one window into its statistics."""

    def __init__(self, index: int, t_start_us: int, window_us: int) -> None:
        self.index, self.t_start_us, self.t_end_us = index, t_start_us, t_start_us + window_us
        self.read = self.kept = self.avf_packets = 0
        self.classes = np.zeros(3, np.int64)
        self.clusters_max = np.zeros(3, np.int64)
        self.band_max_members = 0
        self.kept_parts: list[np.ndarray] = []
        self.dt_parts: list[np.ndarray] = []
        self.last_clusters = None
        self.avf = None
        self.tracked_packets = 0
        self.tracked = None

    def add(self, res) -> None:
        self.read += int(res.events.shape[0])
        self.kept += int(res.filtered.shape[0])
        if res.filtered.shape[0]:
            self.kept_parts.append(res.filtered)
        if res.transitions.shape[0]:
            self.dt_parts.append(res.transitions["dt"])
        self.classes += res.class_counts
        cl = res.clusters
        if cl.shape[0]:
            self.clusters_max = np.maximum(self.clusters_max, np.bincount(cl["cls"], minlength=3)[:3])
            band = cl["count"][cl["cls"] == BAND]
            if band.size:
                self.band_max_members = max(self.band_max_members, int(band.max()))
        self.last_clusters = cl
        if res.avf is not None:
            self.avf_packets += 1
            self.avf = res.avf
        if res.tracker is not None and res.tracker.centre_px is not None:
            self.tracked_packets += 1
            self.tracked = res.tracker

    def stats(self) -> dict:
        return {
            "index": self.index,
            "t_start_us": self.t_start_us,
            "t_end_us": self.t_end_us,
            "events_read": self.read,
            "events_kept": self.kept,
            "transitions": dict(zip(CLASS_KEYS, (int(v) for v in self.classes))),
            "clusters_max": dict(zip(CLASS_KEYS, (int(v) for v in self.clusters_max))),
            "band_cluster_max_members": self.band_max_members,
            "clusters_at_end": [] if self.last_clusters is None else clusters_list(self.last_clusters),
            "avf_packets": self.avf_packets,
            "avf": avf_dict(self.avf),
            "tracked_packets": self.tracked_packets,
            "tracked": tracked_dict(self.tracked),
        }

    def counts(self, sensor_size) -> np.ndarray:
        """The window's kept events counted per pixel, ``(2, height, width)`` int64 (0 OFF, 1 ON)."""
        ev = np.concatenate(self.kept_parts) if self.kept_parts else empty_events()
        h, w = sensor_size.height, sensor_size.width
        flat = (ev["p"].astype(np.int64) * h + ev["y"]) * w + ev["x"]
        return np.bincount(flat, minlength=2 * h * w).reshape(2, h, w)

    def image(self, sensor_size) -> WindowImage:
        counts = self.counts(sensor_size).astype(np.int32)
        cl = [] if self.last_clusters is None else clusters_list(self.last_clusters)
        return WindowImage(self.index, self.t_start_us, counts, cl, avf_dict(self.avf), int(self.classes[BAND]))
