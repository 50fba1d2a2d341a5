"""Replay an event file through the pipeline at full speed and collect per-window statistics.

:func:`replay` streams a recording (any format :func:`evservo.io.open_events` reads, chosen by
content) in packets of ``packet_us`` µs cut on the recording's own clock: with ``t0`` the first
event's time, packet k holds ``t0 + k·packet_us <= t < t0 + (k+1)·packet_us`` and ends at
``t0 + (k+1)·packet_us`` (quiet packets are run too, so clusters expire and the AVF ages out
as they would live). Statistics are gathered per window of ``window_us`` µs, aligned the same
way and a whole number of packets long, from what each packet's
:class:`~evservo.pipeline.PipelineResult` reports at its end:

- ``events_read``, ``events_kept`` (by the noise filter), ``transitions`` per class;
- ``clusters_max``: the most clusters live at a packet end, per class (fast, band, slow);
  ``band_cluster_max_members``: the most members of a live band (class 1) cluster;
  ``clusters_at_end``: the clusters live at the window's last packet end;
- ``avf_packets``: packets whose result holds a valid AVF; ``avf``: the last one of the window.

The images, tracks and Δt histogram for the PNGs (:mod:`evservo.runs.replay_plots`) are kept in
bounded memory: event images only of the ``image_windows`` windows with the most band
transitions, cluster tracks sampled every ``track_sample_us``.
The command line part is :mod:`evservo.cli.replay` (``evservo replay``).
"""

from __future__ import annotations

import heapq
import sys
import time
from collections.abc import Iterator
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from ..events import empty_events
from ..pipeline.classify import BAND
from ..pipeline.classify import CLASS_NAMES as CLASS_KEYS
from .replay_plots import plot_replay

DT_EDGES_US = np.logspace(1, 7, 61)
"""Edges of the replay's Δt histogram: 10 µs to 10 s, ten log-spaced bins per decade."""


@dataclass(frozen=True)
class ReplayConfig:
    """How the recording is cut: ``packet_us`` (µs per packet), ``window_us`` (µs per statistics
    window, a multiple of ``packet_us``), ``image_windows`` (event images kept for the PNG, 0..24),
    ``track_sample_us`` (µs between samples of the cluster tracks, >= ``packet_us`` in effect)."""

    packet_us: int = 1000
    window_us: int = 100_000
    image_windows: int = 6
    track_sample_us: int = 10_000

    def __post_init__(self) -> None:
        for name in ("packet_us", "window_us", "track_sample_us"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v <= 0:
                raise ValueError(f"ReplayConfig.{name} must be a whole number of µs > 0, got {v!r}")
        if self.window_us % self.packet_us:
            raise ValueError(
                f"ReplayConfig.window_us ({self.window_us} µs) must be a multiple of packet_us ({self.packet_us} µs) "
                "so that no packet straddles two windows; e.g. --window-us "
                f"{max(1, round(self.window_us / self.packet_us)) * self.packet_us}"
            )
        if not 0 <= self.image_windows <= 24:
            raise ValueError(f"ReplayConfig.image_windows must be in 0..24, got {self.image_windows!r}")


@dataclass(frozen=True)
class WindowImage:
    """One window's filtered events as counts ``(2, height, width)`` (0 OFF, 1 ON) with its clusters and AVF."""

    index: int
    t_start_us: int
    counts: np.ndarray
    clusters: list
    avf: dict | None
    band_transitions: int


@dataclass
class ReplayResult:
    """Everything a replay found; :func:`summary_dict` turns it into the JSON summary."""

    source: dict
    pipeline_config: object
    replay_config: ReplayConfig
    windows: list = field(default_factory=list)
    images: list = field(default_factory=list)
    tracks: np.ndarray | None = None
    avf_track: np.ndarray | None = None
    dt_counts: np.ndarray = field(default_factory=lambda: np.zeros(DT_EDGES_US.size + 1, np.int64))
    dt_edges_us: np.ndarray = field(default_factory=lambda: DT_EDGES_US.copy())
    wall_time_s: float = 0.0

    @property
    def events_read(self) -> int:
        return sum(w["events_read"] for w in self.windows)

    @property
    def events_kept(self) -> int:
        return sum(w["events_kept"] for w in self.windows)

    def transitions(self) -> dict:
        return {k: sum(w["transitions"][k] for w in self.windows) for k in CLASS_KEYS}


def iter_packets(chunks, packet_us: int) -> Iterator[tuple[int, np.ndarray, int]]:
    """Cut a stream of time-sorted chunks into consecutive packets ``(k, events, t_end_us)``.

    Packet k covers ``[t0 + k·packet_us, t0 + (k+1)·packet_us)`` with ``t0`` the first event's time;
    every k from 0 to the last event's packet is yielded, empty ones too. Chunk boundaries do not
    matter: a packet that goes on in the next chunk is held back until it is complete.
    """
    t0 = None
    k = 0
    carry = None
    for chunk in chunks:
        if chunk.size == 0:
            continue
        buf = chunk if carry is None or carry.size == 0 else np.concatenate((carry, chunk))
        if t0 is None:
            t0 = int(buf["t"][0])
        last_k = (int(buf["t"][-1]) - t0) // packet_us  # may go on in the next chunk
        cuts = np.searchsorted(buf["t"], t0 + np.arange(k, last_k + 1, dtype=np.int64) * packet_us, side="left")
        for i in range(last_k - k):
            yield k + i, buf[cuts[i] : cuts[i + 1]], t0 + (k + i + 1) * packet_us
        carry, k = buf[cuts[-1] :], last_k
    if t0 is not None:
        yield k, carry, t0 + (k + 1) * packet_us


def _avf_dict(avf) -> dict | None:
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


def _clusters_list(clusters: np.ndarray) -> list:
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


class _WindowAccumulator:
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
            "clusters_at_end": [] if self.last_clusters is None else _clusters_list(self.last_clusters),
            "avf_packets": self.avf_packets,
            "avf": _avf_dict(self.avf),
        }

    def image(self, sensor_size) -> WindowImage:
        ev = np.concatenate(self.kept_parts) if self.kept_parts else empty_events()
        h, w = sensor_size.height, sensor_size.width
        flat = (ev["p"].astype(np.int64) * h + ev["y"]) * w + ev["x"]
        counts = np.bincount(flat, minlength=2 * h * w).reshape(2, h, w).astype(np.int32)
        cl = [] if self.last_clusters is None else _clusters_list(self.last_clusters)
        return WindowImage(self.index, self.t_start_us, counts, cl, _avf_dict(self.avf), int(self.classes[BAND]))


def replay(
    path, pipeline_config=None, replay_config: ReplayConfig | None = None, progress: bool = True
) -> ReplayResult:
    """Run the pipeline over the event file ``path`` at full speed; see the module docstring.

    ``pipeline_config``: a :class:`~evservo.pipeline.PipelineConfig` (default: its defaults) whose
    ``sensor_size`` is replaced by the file's. ``progress``: a tqdm bar on stderr. Raises
    ``ValueError`` naming the file for a missing, empty, malformed or unknown file, or one
    that holds no events.
    """
    from dataclasses import replace

    from tqdm import tqdm

    from ..io import open_events
    from ..pipeline import EventPipeline, PipelineConfig

    rc = ReplayConfig() if replay_config is None else replay_config
    src = open_events(path)
    cfg = replace(PipelineConfig() if pipeline_config is None else pipeline_config, sensor_size=src.sensor_size)
    pipe = EventPipeline(cfg)
    result = ReplayResult(
        {"file": str(src.path), "format": src.format, "sensor_size": [src.sensor_size.width, src.sensor_size.height]},
        cfg,
        rc,
    )
    ppw = rc.window_us // rc.packet_us
    sample_every = max(1, rc.track_sample_us // rc.packet_us)
    heap: list = []  # (band transitions, -index, WindowImage): the image_windows busiest windows
    tracks, avf_track = [], []
    acc = None

    def close(a: _WindowAccumulator) -> None:
        result.windows.append(a.stats())
        for dts in a.dt_parts:
            result.dt_counts += np.bincount(
                np.searchsorted(DT_EDGES_US, dts, side="right"), minlength=DT_EDGES_US.size + 1
            )
        if rc.image_windows and a.classes[BAND] > 0:
            key = (int(a.classes[BAND]), -a.index)
            if len(heap) < rc.image_windows:
                heapq.heappush(heap, (*key, a.image(cfg.sensor_size)))
            elif key > heap[0][:2]:
                heapq.heapreplace(heap, (*key, a.image(cfg.sensor_size)))

    def chunks():
        for chunk in src.chunks():
            bar.update(int(chunk.shape[0]))
            yield chunk

    start = time.perf_counter()
    with tqdm(
        total=src.n_events,
        unit="ev",
        unit_scale=True,
        disable=not progress,
        file=sys.stderr,
        desc=src.path.name,
        leave=False,
    ) as bar:
        res = None
        for k, packet, t_end in iter_packets(chunks(), rc.packet_us):
            if acc is None or k // ppw != acc.index:
                if acc is not None:
                    close(acc)
                acc = _WindowAccumulator(k // ppw, t_end - (k % ppw + 1) * rc.packet_us, rc.window_us)
            res = pipe.process(packet, t_end)
            acc.add(res)
            if k % sample_every == 0:
                band = res.clusters[res.clusters["cls"] == BAND]
                tracks.extend((t_end, int(c["id"]), float(c["x"]), float(c["y"]), int(c["count"])) for c in band)
                if res.avf is not None:
                    avf_track.append((t_end, *res.avf.centre_px, res.avf.cluster_id))
        if acc is None:
            raise ValueError(f"{src.path} holds no events (a header without records); there is nothing to replay")
        acc.add(pipe.flush(res.t_us))  # what a median filter still held back
        close(acc)
    result.wall_time_s = time.perf_counter() - start
    result.images = [item[2] for item in sorted(heap, key=lambda item: -item[1])]
    result.tracks = np.array(tracks, dtype=np.float64).reshape(-1, 5)
    result.avf_track = np.array(avf_track, dtype=np.float64).reshape(-1, 4)
    return result


def summary_dict(result: ReplayResult) -> dict:
    """The JSON summary of a replay: source, configuration, totals, per-window statistics, Δt histogram."""
    cfg = asdict(result.pipeline_config)
    windows = result.windows
    n = result.events_read
    return {
        "source": result.source,
        "pipeline_config": cfg,
        "replay_config": asdict(result.replay_config),
        "events_read": n,
        "events_kept": result.events_kept,
        "kept_fraction": result.events_kept / n if n else 0.0,
        "transitions": result.transitions(),
        "n_windows": len(windows),
        "windows_with_band_clusters": sum(1 for w in windows if w["clusters_max"]["band"] > 0),
        "windows_with_avf": sum(1 for w in windows if w["avf_packets"] > 0),
        "band_clusters_over_time": [w["clusters_max"]["band"] for w in windows],
        "avf_found_per_window": [w["avf_packets"] > 0 for w in windows],
        "dt_histogram": {
            "edges_us": [float(e) for e in DT_EDGES_US],
            "counts": [int(c) for c in result.dt_counts],
            "note": "counts[0] below edges_us[0], counts[-1] at or above edges_us[-1]",
        },
        "windows": windows,
        "run": {
            "wall_time_s": round(result.wall_time_s, 3),
            "events_per_s": round(n / result.wall_time_s) if result.wall_time_s > 0 else None,
        },
    }


def write_replay(result: ReplayResult, out_dir, plots: bool = True) -> list[Path]:
    """Write ``out_dir/summary.json`` (atomically) and, with ``plots``, the PNGs; returns the paths."""
    import json

    from ..io import atomic_write

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    target = out / "summary.json"
    with atomic_write(target) as tmp:
        tmp.write_text(json.dumps(summary_dict(result), indent=1) + "\n")
    written = [target]
    if plots:
        written += plot_replay(result, out)
    return written
