"""A live event camera or DV network stream in the app, beside the simulation and the replay (issue 20 item 4).

:func:`live_config` turns what the user typed into an :class:`evservo.io.live.LiveConfig` (a ``ValueError``
saying the expected form). :meth:`LiveFeed.open` connects (blocking, for a worker thread: the reader child
takes a second or two to start) and raises a ``ValueError`` with the reason when it cannot: connection
refused, no camera found, a stream of frames only, no answer. The reader runs in a child process
(:mod:`evservo.io.live`: dv-processing's reader freezes the interpreter it runs in when the stream goes quiet),
so neither the app's event loop nor its sim thread ever calls into dv-processing.

Once connected, a feeder thread iterates :meth:`evservo.io.live.LiveSource.chunks` (which waits out a stopped
stream and reconnects with backoff on its own) and cuts the events into ``packet_us`` packets on the sensor's
clock with :func:`evservo.runs.packets.iter_packets`, exactly as a replay cuts a file. The packets wait in a
bounded backlog (:data:`MAX_BACKLOG_PACKETS`; older ones are dropped and counted when the app falls behind or
is paused). :class:`LiveLoop` has the interface the sim thread needs of a loop (``step``, ``apply``, ``reset``,
``snapshot``, ``dt_s``), like :class:`evservo_app.logic.replay_source.ReplayLoop`: each step runs the next
packet through an :class:`~evservo.pipeline.EventPipeline` at the stream's own sensor size, or waits up to
:data:`STEP_WAIT_S` for one. It paces itself by the data (``paced_by_source``): the runner does not hold it to
the wall clock, so a backlog drains as fast as the pipeline runs. The arm is not driven (no robot is attached):
the snapshot carries the parked simulation's arm, robots and cameras unchanged.

Recording a clip: :meth:`LiveFeed.start_recording` keeps every event received (up to
:data:`MAX_RECORD_EVENTS`), :meth:`LiveFeed.stop_recording` hands them back; the app writes them to an AEDAT4
file atomically (:func:`evservo.io.write_events`) and offers it to the browser as a download.
"""

from __future__ import annotations

import collections
import logging
import threading
import time
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from evservo.events import DVS128, EVENT_DTYPE, SensorSize
from evservo.io.live import LAG_EDGES_US, LiveConfig, LiveSource, parse_address
from evservo.pipeline import EventPipeline
from evservo.runs.packets import iter_packets

from .events_only_snapshot import EventsOnlySnapshot
from .text import md_text

if TYPE_CHECKING:
    from evservo.loop import LoopSettings, Snapshot
    from evservo.pipeline import PipelineConfig, PipelineResult

log = logging.getLogger("evservo.app")

LIVE_PACKET_US = 5000
"""µs of sensor time per live step (as a replay's :data:`~evservo_app.logic.replay_source.REPLAY_PACKET_US`)."""
MAX_BACKLOG_PACKETS = 400
"""Packets waiting for the pipeline at most (400 × 5 ms = 2 s of events; an assumption: more is a lag nobody
wants on a live view). Older ones are dropped and counted (``dropped_events``)."""
STEP_WAIT_S = 0.005
"""How long a step waits for a packet before it returns the unchanged view (s)."""
RATE_WINDOW_S = 2.0
"""The event rate and the lag on screen are over the last this many seconds (wall clock)."""
MAX_RECORD_EVENTS = 8_000_000
"""Most events one clip keeps (13 bytes each in memory: about 100 MB; 400 s of a DVS128 at 20 keps,
4 s at 2 Meps). Recording stops there and says so."""
FOREVER_S = 1e9
"""The feeder listens this long (s): until the user disconnects."""
CONNECT_TIMEOUT_S = 30.0
"""How long the app waits for a source to report its resolution (s). An assumption: the reader child starts
in 1-2 s on an idle machine and took over 10 s here on two loaded cores; a refused connection or a missing
camera is said as soon as the child has started, whatever this is."""
KINDS = ("DV network stream", "USB camera")
"""The sources the "Live camera" folder offers."""
NOT_DRIVEN = "live camera: the arm is not driven (no robot is attached)"
SIMULATED = DVS128
"""The simulated event camera's sensor size; a stream of another size runs at its own."""


def live_config(kind: str, address: str, serial: str = "") -> LiveConfig:
    """The :class:`LiveConfig` for what the "Live camera" folder holds (``kind`` one of :data:`KINDS`)."""
    if kind == KINDS[0]:
        text = str(address).strip()
        try:
            stream = parse_address(text)
        except ValueError:
            raise ValueError(
                f"the stream address must be HOST:PORT with a port in 1..65535 (e.g. 127.0.0.1:7777), got {text!r}"
            ) from None
        return LiveConfig(stream=stream, connect_timeout_s=CONNECT_TIMEOUT_S)
    if kind == KINDS[1]:
        return LiveConfig(stream=None, camera=str(serial).strip(), connect_timeout_s=CONNECT_TIMEOUT_S)
    raise ValueError(f"the live source must be one of {', '.join(KINDS)}, got {kind!r}")


class _LagWindow:
    """Per-event lags (µs) of the last :data:`RATE_WINDOW_S` s over :data:`LAG_EDGES_US`; quantiles of them."""

    def __init__(self) -> None:
        self._parts: collections.deque[tuple[float, np.ndarray]] = collections.deque()
        self._sum = np.zeros(LAG_EDGES_US.size + 1, np.int64)

    def add(self, now_s: float, lags_us: np.ndarray | None) -> None:
        if lags_us is not None and lags_us.size:
            counts = np.bincount(np.searchsorted(LAG_EDGES_US, lags_us, side="right"), minlength=self._sum.size)
            self._parts.append((now_s, counts))
            self._sum += counts
        while self._parts and self._parts[0][0] < now_s - RATE_WINDOW_S:
            self._sum -= self._parts.popleft()[1]

    def quantile_ms(self, q: float) -> float | None:
        total = int(self._sum.sum())
        if total == 0:
            return None
        i = int(np.searchsorted(np.cumsum(self._sum), q * total))
        return float(LAG_EDGES_US[min(i, LAG_EDGES_US.size - 1)]) / 1000


class _RateWindow:
    """Events per second over the last :data:`RATE_WINDOW_S` s from samples of a running total."""

    def __init__(self) -> None:
        self._samples: collections.deque[tuple[float, int]] = collections.deque()

    def add(self, now_s: float, total: int) -> float | None:
        self._samples.append((now_s, total))
        while len(self._samples) > 2 and self._samples[1][0] <= now_s - RATE_WINDOW_S:
            self._samples.popleft()
        t0, n0 = self._samples[0]
        return (total - n0) / (now_s - t0) if now_s - t0 >= 0.2 else None


class LiveFeed:
    """A connected :class:`LiveSource` and the thread that cuts its events into packets; see the module docstring.

    Thread-safe for its users: the feeder thread writes, the sim thread :meth:`take`\\ s, the GUI reads
    :attr:`status`, :attr:`detail`, :attr:`counters` and the recording."""

    def __init__(self, config: LiveConfig, packet_us: int = LIVE_PACKET_US) -> None:
        self.config = config
        self.packet_us = packet_us
        self.status = "connecting"
        self.detail = config.name
        self.error: str | None = None  # why the feed ended, when it did by a fault
        self._source = LiveSource(config, self._on_status)
        self.sensor_size: SensorSize | None = None
        self.camera_name = ""
        self._lock = threading.Lock()
        self._packets: collections.deque[tuple[np.ndarray, int]] = collections.deque()
        self._ready = threading.Event()
        self.dropped_events = 0
        self._recording: list[np.ndarray] | None = None
        self._recorded = 0
        self.record_full = False
        self._thread: threading.Thread | None = None
        self._resumed_t = -(2**62)

    @classmethod
    def open(cls, config: LiveConfig, packet_us: int = LIVE_PACKET_US) -> LiveFeed:
        """Connect (blocking: up to ``config.connect_timeout_s`` and the child's start) and start the feeder.
        A ``ValueError`` with the reason when it cannot connect; nothing is left running then."""
        feed = cls(config, packet_us)
        try:
            feed.sensor_size = feed._source.connect()
        except BaseException:
            feed._source.close()
            raise
        feed.camera_name = feed._source.camera_name
        feed._thread = threading.Thread(target=feed._run, name="evservo-live", daemon=True)
        feed._thread.start()
        return feed

    @property
    def counters(self):
        """The source's :class:`evservo.io.live.LiveCounters` (events, gaps, connects, …)."""
        return self._source.counters

    @property
    def name(self) -> str:
        return self.config.name

    def _on_status(self, status: str, detail: str) -> None:
        if status == "connecting" and self.counters.connects:  # a reconnection: still waiting for the stream
            status, detail = "waiting", f"reconnecting to {detail}"
        if status == "ended" and self.error is None and not self._source.stopping:
            self.error = "the stream ended and reconnecting gave up"
        self.status, self.detail = status, detail

    def _tap(self, chunks):
        gaps = 0
        for ev in chunks:
            if self.counters.gaps != gaps:  # the first chunk after a gap: packets before it are stale now
                gaps, self._resumed_t = self.counters.gaps, int(ev["t"][0])
            rec = self._recording
            if rec is not None and not self.record_full:
                room = MAX_RECORD_EVENTS - self._recorded
                part = ev[:room]
                with self._lock:
                    if self._recording is not None:
                        self._recording.append(part)
                        self._recorded += int(part.size)
                        self.record_full = self._recorded >= MAX_RECORD_EVENTS
            yield ev

    def _run(self) -> None:
        """The feeder thread: packets into the backlog until :meth:`close` or the source ends."""
        try:
            chunks = self._tap(self._source.chunks(FOREVER_S))
            for _, events, t_end in iter_packets(chunks, self.packet_us, where=self.name):
                stale = t_end <= self._resumed_t  # held by the cutter through a gap
                with self._lock:
                    self._packets.append((events, t_end, stale))
                    while len(self._packets) > MAX_BACKLOG_PACKETS:
                        self.dropped_events += int(self._packets.popleft()[0].size)
                self._ready.set()
        except ValueError as exc:  # e.g. the camera came back at another resolution
            self.error = str(exc)
        except Exception as exc:  # never a dead thread without a word
            log.exception("the live source %s failed", self.name)
            self.error = f"the live source failed ({type(exc).__name__}: {exc}); see the server log"
        finally:
            self._source.close()
            self.status = "ended"
            self._ready.set()

    def take(self, timeout_s: float = STEP_WAIT_S) -> tuple[np.ndarray, int, bool] | None:
        """The oldest waiting packet ``(events, t_end_us, stale)``, waiting up to ``timeout_s`` for one; else None.
        ``stale``: the cutter held it through a gap in the stream (it ends before the first event after the gap),
        so its events' lag says how long the gap was, not how late the stream is."""
        for attempt in (0, 1):
            with self._lock:
                if self._packets:
                    return self._packets.popleft()
                self._ready.clear()
            if attempt == 0:
                if self.status == "ended":
                    time.sleep(timeout_s)  # nothing will come: do not spin the sim thread
                    return None
                self._ready.wait(timeout_s)
        return None

    @property
    def backlog(self) -> int:
        """Packets waiting for the pipeline."""
        return len(self._packets)

    # ------------------------------------------------------------ recording
    @property
    def recording(self) -> bool:
        return self._recording is not None

    @property
    def recorded_events(self) -> int:
        return self._recorded

    def start_recording(self) -> None:
        """Keep every event received from now (a recording already running goes on)."""
        with self._lock:
            if self._recording is None:
                self._recording, self._recorded, self.record_full = [], 0, False

    def stop_recording(self) -> np.ndarray:
        """The events received since :meth:`start_recording` (time-sorted, EVENT_DTYPE); recording stops.
        A ``ValueError`` when nothing was being recorded."""
        with self._lock:
            parts, self._recording = self._recording, None
        if parts is None:
            raise ValueError("no clip is being recorded; press 'Start recording' first")
        return np.concatenate(parts) if parts else np.zeros(0, EVENT_DTYPE)

    def close(self) -> None:
        """Stop the feeder and kill the reader child (quick: the thread ends on its own soon after)."""
        self._source.stop()
        self._ready.set()


@dataclass(frozen=True)
class LiveSnapshot(EventsOnlySnapshot):
    """What the GUI reads while the live source runs (the fields :func:`evservo_app.logic.view.view_of` looks for,
    and the live figures for the status line).

    ``sim_time_s``: sensor seconds since the first event at the current packet's end; ``rate_eps``: events
    received per second over :data:`RATE_WINDOW_S` (wall clock); ``lag_p50_ms``, ``lag_p99_ms``: from an
    event's timestamp to the app's pipeline running it, over the same window (ms; meaningful when the sensor
    stamps on this host's clock, as DV cameras and ``evservo stream`` do); ``q``, ``robot_poses``,
    ``camera_poses``: the parked simulation's, unchanged (the arm is not driven).
    """

    live_name: str
    live_status: str
    live_detail: str
    live_error: str | None
    sensor_size: SensorSize
    camera_name: str
    rate_eps: float | None
    lag_p50_ms: float | None
    lag_p99_ms: float | None
    events_received: int
    events_run: int
    gaps: int
    connects: int
    dropped_events: int
    recording: bool
    recorded_events: int
    record_full: bool
    stage_reason: str = NOT_DRIVEN
    mode: str = "live"


class LiveLoop:
    """Steps the packets of a :class:`LiveFeed` through the pipeline, one per :meth:`step` (see the module
    docstring). :meth:`close` ends the feed."""

    paced_by_source = True
    """The runner does not pace this loop to the wall clock: the data does."""

    def __init__(self, feed: LiveFeed, settings: LoopSettings, idle: Snapshot | None = None) -> None:
        self.feed = feed
        self.dt_s = feed.packet_us / 1e6
        self.settings = settings
        self.sensor_size = feed.sensor_size or SIMULATED
        self._idle = idle
        self._pending: LoopSettings | None = None
        self._t0: int | None = None
        self._events_run = 0
        self._rate = _RateWindow()
        self._lags = _LagWindow()
        self._rate_eps: float | None = None
        self.reset()

    def pipeline_config(self, settings: LoopSettings) -> PipelineConfig:
        """The pipeline part of ``settings`` on the stream's sensor size."""
        return replace(settings.pipeline, sensor_size=self.sensor_size)

    def apply(self, settings: LoopSettings) -> None:
        """Take ``settings`` (the pipeline part) at the next packet."""
        self.pipeline_config(settings)  # raises now when it cannot apply
        self._pending = settings

    def reset(self) -> LiveSnapshot:
        """A fresh pipeline from the next packet (the connection stays)."""
        self._pipeline = EventPipeline(self.pipeline_config(self.settings))
        self._j = 0
        self.snapshot = self._snapshot(None, getattr(self, "snapshot", None))
        return self.snapshot

    def step(self) -> LiveSnapshot:
        if self._pending is not None:
            self.settings, self._pending = self._pending, None
            self._pipeline.reconfigure(self.pipeline_config(self.settings))
        got = self.feed.take(STEP_WAIT_S)
        now = time.monotonic()
        self._rate_eps = self._rate.add(now, self.feed.counters.events)
        if got is None:  # the last packet's result again: the panels keep its histogram, clusters and AVF
            self._lags.add(now, None)
            self.snapshot = self._snapshot(self.snapshot.pipeline_result, self.snapshot)
            return self.snapshot
        events, t_end, stale = got
        if self._t0 is None:
            self._t0 = t_end - self.feed.packet_us
        result = self._pipeline.process(events, t_end)
        self._lags.add(now, None if stale else time.time_ns() // 1000 - events["t"])
        self._events_run += int(events.size)
        self._j += 1
        self.snapshot = self._snapshot(result, None, (t_end - self._t0) / 1e6)
        return self.snapshot

    def _snapshot(self, result: PipelineResult | None, last: LiveSnapshot | None, t_s: float | None = None):
        cfg = self._pipeline.config
        feed, idle = self.feed, self._idle
        c = feed.counters
        if t_s is None:
            t_s = last.sim_time_s if last is not None else 0.0
        return LiveSnapshot(
            sim_time_s=t_s,
            step_index=self._j,
            pipeline_result=result,
            pipeline_config=cfg,
            band_us=(cfg.classify.tau1_us, cfg.classify.tau2_us),
            tau_b_us=getattr(result, "tau_b_us", None) if result is not None else getattr(last, "tau_b_us", None),
            event_rate_eps=self._rate_eps,
            live_name=feed.name,
            live_status=feed.status,
            live_detail=feed.detail,
            live_error=feed.error,
            sensor_size=self.sensor_size,
            camera_name=feed.camera_name,
            rate_eps=self._rate_eps,
            lag_p50_ms=self._lags.quantile_ms(0.5),
            lag_p99_ms=self._lags.quantile_ms(0.99),
            events_received=int(c.events),
            events_run=self._events_run,
            gaps=int(c.gaps),
            connects=int(c.connects),
            dropped_events=int(feed.dropped_events),
            recording=feed.recording,
            recorded_events=feed.recorded_events,
            record_full=feed.record_full,
            q=getattr(idle, "q", None),
            robot_poses=getattr(idle, "robot_poses", None),
            camera_poses=getattr(idle, "camera_poses", None),
        )

    def close(self) -> None:
        self.feed.close()

    def capture_sd(self, *args, **kwargs):
        raise ValueError("s_d cannot be captured from the live camera (the arm is not driven); 'Disconnect' first")

    def force_stage(self, stage):
        raise ValueError("no stages with the live camera (the arm is not driven); press 'Disconnect' first")


def _size_text(size: SensorSize) -> str:
    text = f"{size.width}×{size.height} px"
    if size != SIMULATED:
        sim = f"{SIMULATED.width}×{SIMULATED.height}"
        text += f" (not the simulated DVS128's {sim}: the pipeline runs at the stream's size)"
    return text


def _ms(value: float | None) -> str:
    return "–" if value is None else f"{value:.3g} ms"


def live_status_markdown(snap: LiveSnapshot, playing: bool) -> str:
    """The status block while the live source runs: what, in which state, the rate and the lag."""
    name = md_text(snap.live_name)
    if snap.live_status == "live":
        rate = "–" if snap.rate_eps is None else f"{snap.rate_eps:,.0f} ev/s"
        lag = f"lag p50 {_ms(snap.lag_p50_ms)} p99 {_ms(snap.lag_p99_ms)}"
        if snap.lag_p50_ms is not None and snap.lag_p50_ms >= LAG_EDGES_US[-1] / 1000:
            lag = "lag n/a (the stream's clock is not this host's)"
        head = f"**Live: {name}** · {rate} · {lag}"
    elif snap.live_status == "waiting":
        head = (
            f"**Waiting for {name}**: {md_text(snap.live_detail)}; the source reconnects with backoff, "
            "nothing else stops"
        )
    elif snap.live_status == "connecting":
        head = f"**Connecting to {name}** …"
    else:
        why = snap.live_error or "disconnected"
        head = f"**Live source ended ({name})**: {md_text(why)}; press 'Connect' to try again or 'Disconnect'"
    if not playing:
        head += " (paused: events beyond 2 s of backlog are dropped)"
    camera = f" {md_text(snap.camera_name)}" if snap.camera_name else ""
    lines = [
        head,
        f"sensor{camera} {_size_text(snap.sensor_size)}",
        f"{snap.events_received:,} events received, {snap.events_run:,} run · gaps: {snap.gaps} · "
        f"reconnections: {max(0, snap.connects - 1)} · dropped (behind): {snap.dropped_events:,}",
    ]
    if snap.recording:
        full = f" — full at {MAX_RECORD_EVENTS:,}, press 'Stop and download'" if snap.record_full else ""
        lines.append(f"● recording a clip: {snap.recorded_events:,} events{full}")
    else:
        lines.append("not recording · 'Start recording' keeps the events for an .aedat4 download")
    lines.append(f"{NOT_DRIVEN} · 'Disconnect' returns to the simulation")
    return "  \n".join(lines)
