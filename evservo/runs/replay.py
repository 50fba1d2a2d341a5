"""Replay an event file through the pipeline at full speed and collect per-window statistics.

:func:`replay` streams a recording (any format :func:`evservo.io.open_events` reads, chosen by
content) in packets of ``packet_us`` µs cut on the recording's own clock: with ``t0`` the first
event's time, packet k holds ``t0 + k·packet_us <= t < t0 + (k+1)·packet_us`` and ends at
``t0 + (k+1)·packet_us`` (quiet packets are run too, so clusters expire and the AVF ages out
as they would live — up to ``max_quiet_us`` after an event; the rest of a longer gap is skipped,
so time and memory follow the events, not the time span: :mod:`evservo.runs.packets`). AEDAT4
files are read in a child process with a timeout (:mod:`evservo.io.isolated`). Statistics are
gathered per window of ``window_us`` µs, aligned the same way and a whole number of packets
long, from what each packet's :class:`~evservo.pipeline.PipelineResult` reports at its end:

- ``events_read``, ``events_kept`` (by the noise filter), ``transitions`` per class;
- ``clusters_max``: the most clusters live at a packet end, per class (fast, band, slow);
  ``band_cluster_max_members``: the most members of a live band (class 1) cluster;
  ``clusters_at_end``: the clusters live at the window's last packet end;
- ``avf_packets``: packets whose result holds a valid AVF; ``avf``: the last one of the window;
- ``tracked_packets``, ``tracked``: the same for the event tracker's tracked object, when the
  pipeline config runs the tracker (``PipelineConfig.tracker``; ``evservo replay --source tracker``).

The images, tracks and Δt histogram for the PNGs (:mod:`evservo.runs.replay_plots`) are kept in
bounded memory: event images only of the ``image_windows`` windows with the most band
transitions, cluster tracks sampled every ``track_sample_us``; the tracker's track (time µs, centre
x, y px, velocity px/s, id) at every packet end with a supported cluster, and the kept events of the
whole recording counted per pixel and polarity, window by window (the tracker plot's background).
The command line part is :mod:`evservo.cli.replay` (``evservo replay``).
"""

from __future__ import annotations

import heapq
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from ..events import SensorSize
from ..pipeline.classify import BAND
from ..pipeline.classify import CLASS_NAMES as CLASS_KEYS
from .packets import DEFAULT_MAX_QUIET_US, iter_packets
from .replay_plots import plot_replay
from .replay_windows import WindowAccumulator

__all__ = ["DT_EDGES_US", "ChunkSource", "ReplayConfig", "ReplayResult", "iter_packets", "replay", "replay_source"]
__all__ += ["summary_dict", "write_replay"]

LIVE_FORMATS = ("dv-network", "camera")
""":attr:`ChunkSource.format` of live sources (:mod:`evservo.io.live`)."""
DT_EDGES_US = np.logspace(1, 7, 61)
"""Edges of the replay's Δt histogram: 10 µs to 10 s, ten log-spaced bins per decade."""


@dataclass(frozen=True)
class ReplayConfig:
    """How the recording is cut: ``packet_us`` (µs per packet), ``window_us`` (µs per statistics
    window, a multiple of ``packet_us``), ``image_windows`` (event images kept for the PNG, 0..24),
    ``track_sample_us`` (µs between samples of the cluster tracks, >= ``packet_us`` in effect),
    ``max_quiet_us`` (µs of quiet packets run after an event before the rest of a gap is skipped)."""

    packet_us: int = 1000
    window_us: int = 100_000
    image_windows: int = 6
    track_sample_us: int = 10_000
    max_quiet_us: int = DEFAULT_MAX_QUIET_US

    def __post_init__(self) -> None:
        for name in ("packet_us", "window_us", "track_sample_us", "max_quiet_us"):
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
    tracker_track: np.ndarray | None = None
    """(n, 6): t_us, x, y (px), vx, vy (px/s), tracked id; None when the tracker was not run."""
    event_counts: np.ndarray | None = None
    """(2, height, width) kept events of the whole recording per polarity (0 OFF, 1 ON); None when the
    tracker was not run (only its plot draws them)."""
    dt_counts: np.ndarray = field(default_factory=lambda: np.zeros(DT_EDGES_US.size + 1, np.int64))
    dt_edges_us: np.ndarray = field(default_factory=lambda: DT_EDGES_US.copy())
    wall_time_s: float = 0.0
    quiet_skipped_us: int = 0
    extra: dict = field(default_factory=dict)
    """More top-level entries of the summary (``evservo live`` puts its source's counters under ``live``)."""

    @property
    def events_read(self) -> int:
        return sum(w["events_read"] for w in self.windows)

    @property
    def events_kept(self) -> int:
        return sum(w["events_kept"] for w in self.windows)

    def transitions(self) -> dict:
        return {k: sum(w["transitions"][k] for w in self.windows) for k in CLASS_KEYS}


@dataclass(frozen=True)
class ChunkSource:
    """What a replay runs over: ``path`` (a file, or a live source's name such as ``tcp://HOST:PORT``),
    its ``format``, the ``sensor_size``, ``n_events`` when known, and ``chunks()``: time-sorted event arrays."""

    path: Path | str
    format: str
    sensor_size: SensorSize
    n_events: int | None
    chunks: Callable[[], Iterator[np.ndarray]]


def _open(path: Path, chunk_events: int = 100_000) -> ChunkSource:
    """The recording at ``path`` as chunks; an AEDAT4 file is read whole in a child process with a timeout."""
    from ..io import detect_format, isolated, open_events

    if detect_format(path) == "aedat4":
        events, size = isolated.read_aedat4_isolated(path, timeout_s=isolated.AEDAT4_TIMEOUT_S)
        chunks = lambda: (events[i : i + chunk_events] for i in range(0, events.size, chunk_events))
        return ChunkSource(path, "aedat4", size, int(events.size), chunks)
    src = open_events(path, chunk_events)
    return ChunkSource(src.path, src.format, src.sensor_size, src.n_events, src.chunks)


def replay(
    path, pipeline_config=None, replay_config: ReplayConfig | None = None, progress: bool = True
) -> ReplayResult:
    """Run the pipeline over the event file ``path`` at full speed; see the module docstring.

    ``pipeline_config``: a :class:`~evservo.pipeline.PipelineConfig` (default: its defaults) whose
    ``sensor_size`` is replaced by the file's. ``progress``: a tqdm bar on stderr. Raises
    ``ValueError`` naming the file for a missing, empty, malformed or unknown file, or one
    that holds no events.
    """
    return replay_source(_open(Path(path)), pipeline_config, replay_config, progress)


def replay_source(
    src: ChunkSource, pipeline_config=None, replay_config: ReplayConfig | None = None, progress: bool = True
) -> ReplayResult:
    """:func:`replay` over any :class:`ChunkSource` (a file opened by :func:`replay`, or a live source:
    :mod:`evservo.cli.live`); the pipeline runs at ``src.sensor_size``."""
    from dataclasses import replace

    from tqdm import tqdm

    from ..pipeline import EventPipeline, PipelineConfig

    rc = ReplayConfig() if replay_config is None else replay_config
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
    tracks, avf_track, tracker_track = [], [], []
    if cfg.tracker is not None:
        result.event_counts = np.zeros((2, cfg.sensor_size.height, cfg.sensor_size.width), np.int64)
    acc = None

    def close(a: WindowAccumulator) -> None:
        result.windows.append(a.stats())
        if result.event_counts is not None:  # the tracker plot's background
            result.event_counts += a.counts(cfg.sensor_size)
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
        desc=Path(str(src.path)).name,
        leave=False,
    ) as bar:
        res, last_k = None, None
        for k, packet, t_end in iter_packets(chunks(), rc.packet_us, rc.max_quiet_us, str(src.path)):
            if last_k is not None and k > last_k + 1:
                result.quiet_skipped_us += (k - last_k - 1) * rc.packet_us
            last_k = k
            if acc is None or k // ppw != acc.index:
                if acc is not None:
                    close(acc)
                acc = WindowAccumulator(k // ppw, t_end - (k % ppw + 1) * rc.packet_us, rc.window_us)
            res = pipe.process(packet, t_end)
            acc.add(res)
            tr = res.tracker
            if tr is not None and tr.centre_px is not None:
                tracker_track.append((t_end, *tr.centre_px, *tr.velocity_px_s, tr.tracked_id))
            if k % sample_every == 0:
                band = res.clusters[res.clusters["cls"] == BAND]
                tracks.extend((t_end, int(c["id"]), float(c["x"]), float(c["y"]), int(c["count"])) for c in band)
                if res.avf is not None:
                    avf_track.append((t_end, *res.avf.centre_px, res.avf.cluster_id))
        if acc is None:
            if src.format in LIVE_FORMATS:
                raise ValueError(f"{src.path} sent no events; is the sensor covered or the stream paused?")
            raise ValueError(f"{src.path} holds no events (a header without records); there is nothing to replay")
        acc.add(pipe.flush(res.t_us))  # what a median filter still held back
        close(acc)
    result.wall_time_s = time.perf_counter() - start
    result.images = [item[2] for item in sorted(heap, key=lambda item: -item[1])]
    result.tracks = np.array(tracks, dtype=np.float64).reshape(-1, 5)
    result.avf_track = np.array(avf_track, dtype=np.float64).reshape(-1, 4)
    if cfg.tracker is not None:
        result.tracker_track = np.array(tracker_track, dtype=np.float64).reshape(-1, 6)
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
        "quiet_skipped_s": result.quiet_skipped_us / 1e6,
        "band_clusters_over_time": [w["clusters_max"]["band"] for w in windows],
        "avf_found_per_window": [w["avf_packets"] > 0 for w in windows],
        "tracker_run": result.tracker_track is not None,
        "windows_with_track": sum(1 for w in windows if w["tracked_packets"] > 0),
        "tracked_packets": int(0 if result.tracker_track is None else result.tracker_track.shape[0]),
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
        **result.extra,
    }


REPLAY_OUTPUTS = frozenset(
    {"summary.json", "event_windows.png", "dt_histogram.png", "cluster_tracks.png", "tracker_track.png"}
)
"""The files :func:`write_replay` writes: an ``--out`` holding only these is an earlier replay, replaced whole."""
REPLAY_OUTPUT_BYTES = 5_000_000
"""Free space a replay's outputs need (bytes; the short real recording's summary and three PNGs took 510 kB)."""


def write_replay(result: ReplayResult, out_dir, plots: bool = True) -> list[Path]:
    """Write ``out_dir/summary.json`` and, with ``plots``, the PNGs as one set (all replace the earlier set
    at once, or none does: :func:`evservo.io.atomic.output_set`); returns the paths."""
    import json

    from ..io.atomic import output_set

    out = Path(out_dir)
    with output_set(out) as stage:
        (stage / "summary.json").write_text(json.dumps(summary_dict(result), indent=1) + "\n")
        names = ["summary.json"]
        if plots:
            names += [p.name for p in plot_replay(result, stage)]
    return [out / name for name in names]
