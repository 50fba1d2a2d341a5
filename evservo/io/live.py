"""A live event source: a DV network stream (``HOST:PORT``) or a USB event camera, read in a child process.

dv-processing's readers (``dv.io.NetworkReader``, ``dv.io.camera``) block inside C++ without
releasing the GIL when the stream is quiet (tried here: after DV's server closes,
``getNextEventBatch()`` never returns and every thread of the process stops). So the reader runs in
a fresh child process (``spawn``) that hands each batch to the parent over a pipe as raw
:data:`~evservo.events.EVENT_DTYPE` bytes; the parent never calls into dv-processing. When no batch
comes for :attr:`LiveConfig.quiet_s` the parent says ``waiting``, kills the child (SIGKILL works on a
frozen interpreter) and connects again with a doubling backoff, up to :attr:`LiveConfig.max_reconnects`.

:meth:`LiveSource.connect` waits for the sensor's resolution (events stay at the sensor's own size);
:meth:`LiveSource.chunks` yields time-sorted event arrays on the sensor's clock, for
:func:`evservo.runs.packets.iter_packets` to cut into 1 ms packets as a replay does.
:class:`LiveCounters` holds what arrived: events, batches, gaps (quiet spells), reconnects, and the lag
from each event's timestamp to its delivery to the consumer (µs: transport, the pipe and any backlog
behind the pipeline; meaningful when the sensor stamps events
on this host's wall clock, as DV cameras and ``evservo stream`` do).
"""

from __future__ import annotations

import json
import multiprocessing
import queue
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

import numpy as np

from ..events import EVENT_DTYPE, SensorSize

LAG_EDGES_US = np.logspace(0, 8, 161)
"""Edges of the lag histogram: 1 µs to 100 s, twenty log-spaced bins per decade."""
KILL_GRACE_S = 5.0
"""How long to wait for a killed reader child to be reaped (s)."""
STOP_POLL_S = 0.1
"""While connecting, how often :class:`LiveSource` looks whether :meth:`LiveSource.stop` was called (s)."""


def parse_address(text: str) -> tuple[str, int]:
    """``"HOST:PORT"`` → ``(host, port)``; a ``ValueError`` saying the expected form otherwise."""
    host, sep, port = str(text).rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ValueError(f"--stream must be HOST:PORT with a port in 1..65535 (e.g. 127.0.0.1:7777), got {text!r}")
    return host, int(port)


@dataclass(frozen=True)
class LiveConfig:
    """Where the events come from and how patiently.

    ``stream``: ``(host, port)`` of a DV network stream, or None for a camera; ``camera``: a serial
    number, or ``""`` for the first camera found (used when ``stream`` is None). ``connect_timeout_s``
    (s): how long a connection may take to report its resolution (an assumption: a spawned child starts
    in about 1-2 s here, a loopback connection in milliseconds). ``quiet_s`` (s): no batch for this
    long is a gap (an assumption: a DVS with background activity of ~0.1 Hz per pixel sends a batch every
    few ms, so 2 s of silence means the stream stopped). ``backoff_s``, ``backoff_max_s`` (s): the wait
    before the first reconnection, doubled each failure up to the maximum (assumptions: quick after a
    restart of the stream, no busy retrying of a camera that is gone). ``max_reconnects``: failed
    attempts in a row after which the source ends (None: keep trying until the duration is over).
    """

    stream: tuple[str, int] | None = None
    camera: str = ""
    connect_timeout_s: float = 10.0
    quiet_s: float = 2.0
    backoff_s: float = 0.5
    backoff_max_s: float = 8.0
    max_reconnects: int | None = None

    def __post_init__(self) -> None:
        for name in ("connect_timeout_s", "quiet_s", "backoff_s", "backoff_max_s"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or not 0 < v < float("inf"):
                raise ValueError(f"LiveConfig.{name} must be a number of seconds > 0, got {v!r}")
        if self.max_reconnects is not None and (not isinstance(self.max_reconnects, int) or self.max_reconnects < 0):
            raise ValueError(f"--reconnects must be a whole number >= 0, got {self.max_reconnects!r}")

    @property
    def name(self) -> str:
        """The source as a user names it: ``tcp://HOST:PORT`` or ``camera:SERIAL`` (``camera:first``)."""
        if self.stream is not None:
            return f"tcp://{self.stream[0]}:{self.stream[1]}"
        return f"camera:{self.camera or 'first'}"


@dataclass
class LiveCounters:
    """What the source received. ``events``, ``batches``: delivered to the consumer; ``gaps``: quiet spells
    longer than ``quiet_s``; ``connects``: connections that reported a resolution; ``failed_connects``;
    ``dropped_backwards``: events older than the last one delivered (after a reconnection), dropped;
    ``lag_counts``: per-event lag (delivery to the consumer − timestamp, µs) over :data:`LAG_EDGES_US`
    (``[0]`` below 1 µs, negative included; ``[-1]`` at or above 100 s)."""

    events: int = 0
    batches: int = 0
    gaps: int = 0
    connects: int = 0
    failed_connects: int = 0
    dropped_backwards: int = 0
    lag_counts: np.ndarray = field(default_factory=lambda: np.zeros(LAG_EDGES_US.size + 1, np.int64))
    arrival_lag_counts: np.ndarray = field(default_factory=lambda: np.zeros(LAG_EDGES_US.size + 1, np.int64))
    """The same for the arrival in the parent (before any backlog behind the consumer): the transport's share."""

    def add_lags(self, lag_us: np.ndarray, arrival_lag_us: np.ndarray) -> None:
        for counts, lags in ((self.lag_counts, lag_us), (self.arrival_lag_counts, arrival_lag_us)):
            counts += np.bincount(np.searchsorted(LAG_EDGES_US, lags, side="right"), minlength=LAG_EDGES_US.size + 1)

    def lag_quantile_us(self, q: float, arrival: bool = False) -> float | None:
        """The ``q`` quantile of the per-event lag (µs; the upper edge of its bin), or None before any event;
        ``arrival``: of the lag to the arrival in the parent instead of the delivery to the consumer."""
        counts = self.arrival_lag_counts if arrival else self.lag_counts
        total = int(counts.sum())
        if total == 0:
            return None
        i = int(np.searchsorted(np.cumsum(counts), q * total))
        return float(LAG_EDGES_US[min(i, LAG_EDGES_US.size - 1)])

    def as_dict(self) -> dict:
        p50, p99 = self.lag_quantile_us(0.5), self.lag_quantile_us(0.99)
        a50, a99 = self.lag_quantile_us(0.5, True), self.lag_quantile_us(0.99, True)
        return {
            "events": self.events,
            "batches": self.batches,
            "gaps": self.gaps,
            "connects": self.connects,
            "failed_connects": self.failed_connects,
            "dropped_backwards": self.dropped_backwards,
            "lag_p50_ms": None if p50 is None else p50 / 1000,
            "lag_p99_ms": None if p99 is None else p99 / 1000,
            "arrival_lag_p50_ms": None if a50 is None else a50 / 1000,
            "arrival_lag_p99_ms": None if a99 is None else a99 / 1000,
            "lag_note": "delivery to the pipeline minus the event's timestamp; upper edge of a 1/20-decade bin",
        }


def _send(conn, kind: str, **payload) -> None:
    conn.send_bytes(b"J" + json.dumps({"kind": kind, **payload}).encode())


def _open_reader(dv, stream, camera: str):
    """Child side: the dv-processing reader, or raise ``ValueError`` with the user's message."""
    if stream is not None:
        host, port = stream
        try:
            reader = dv.io.NetworkReader(host, int(port))
        except Exception as exc:  # dv raises RuntimeError/OSError-like errors with the socket's message
            why = str(exc).split(" [")[0]  # boost's source location follows in brackets
            raise ValueError(
                f"cannot connect to {host}:{port} ({why}); is DV's network output or `evservo stream` running there?"
            ) from None
        if not reader.isEventStreamAvailable():
            raise ValueError(f"{host}:{port} sends no event stream (frames only?); point it at an event output")
        return reader
    found = dv.io.camera.discover()
    if not found:
        raise ValueError("no camera found: plug in a DVS128, DAVIS or DVXplorer (and check its USB permissions)")
    if not camera:
        return dv.io.camera.open()
    try:
        return dv.io.camera.open(camera)
    except Exception as exc:
        raise ValueError(f"camera {camera!r} not found ({exc}); cameras found: {len(found)}") from None


def _reader_child(conn, stream, camera: str) -> None:
    """Child process: open the reader, send its resolution, then every event batch as raw bytes."""
    try:
        import dv_processing as dv

        from .aedat4 import from_dv_numpy

        reader = _open_reader(dv, stream, camera)
        w, h = reader.getEventResolution()
        _send(conn, "hello", width=int(w), height=int(h), name=str(reader.getCameraName()))
        while True:
            batch = reader.getNextEventBatch()  # may block for good when the stream is quiet: the parent kills us
            if batch is None:
                if not reader.isRunning():
                    _send(conn, "end")
                    return
                time.sleep(0.0005)
                continue
            if len(batch):
                conn.send_bytes(b"E" + from_dv_numpy(batch.numpy()).tobytes())
    except ValueError as exc:
        _send(conn, "error", message=str(exc))
    except (BrokenPipeError, EOFError, OSError):  # the parent went away
        return
    except Exception as exc:
        _send(conn, "error", message=f"the event reader failed: {type(exc).__name__}: {exc}")


def _now_us() -> int:
    return time.time_ns() // 1000


def _drain(conn, inbox: queue.Queue) -> None:
    """Parent thread: move the child's messages into ``inbox`` as they come (``b""`` once the pipe closes),
    so the child never blocks on a full pipe while the pipeline is busy (DV's writer would drop packets)."""
    while True:
        try:
            msg = conn.recv_bytes()
        except (EOFError, OSError):
            inbox.put((_now_us(), b""))
            return
        inbox.put((_now_us(), msg))


class LiveSource:
    """One live source; see the module docstring. Use as a context manager (the child is always killed).

    ``on_status(status, detail)`` is called with ``"connecting"``, ``"live"``, ``"waiting"`` and
    ``"ended"``; :attr:`status` holds the last one. :meth:`stop` (any thread) ends :meth:`chunks` soon.
    """

    def __init__(self, config: LiveConfig, on_status: Callable[[str, str], None] | None = None) -> None:
        self.config = config
        self.counters = LiveCounters()
        self.sensor_size: SensorSize | None = None
        self.camera_name = ""
        self.status = "idle"
        self._on_status = on_status
        self._proc = None
        self._conn = None
        self._inbox: queue.Queue | None = None
        self._last_t: int | None = None
        self._stopping = threading.Event()

    def stop(self) -> None:
        """Ask :meth:`chunks` to end (from any thread, e.g. an app's): it stops waiting and reconnecting and
        ends within about :data:`STOP_POLL_S` (or ``quiet_s`` while it waits for a batch); the child is killed
        now. Idempotent."""
        self._stopping.set()
        proc = self._proc
        if proc is not None and proc.is_alive():
            proc.kill()  # its pipe closes: the drain thread wakes the consumer

    @property
    def stopping(self) -> bool:
        """Whether :meth:`stop` was called."""
        return self._stopping.is_set()

    def _set(self, status: str, detail: str = "") -> None:
        self.status = status
        if self._on_status is not None:
            self._on_status(status, detail)

    def __enter__(self) -> LiveSource:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Kill the reader child (if any) and reap it."""
        proc, conn = self._proc, self._conn
        self._proc = self._conn = None
        if proc is not None:
            if proc.is_alive():
                proc.kill()
            proc.join(KILL_GRACE_S)
        if conn is not None:
            conn.close()

    def _start(self, deadline: float) -> str | None:
        """Start a child and wait for its resolution; None when connected, else the reason it failed."""
        self.close()
        if self._stopping.is_set():
            return f"{self.config.name}: stopped"
        self._set("connecting", self.config.name)
        ctx = multiprocessing.get_context("spawn")
        parent, child = ctx.Pipe(duplex=False)
        proc = ctx.Process(target=_reader_child, args=(child, self.config.stream, self.config.camera), daemon=True)
        proc.start()
        child.close()
        self._proc, self._conn = proc, parent
        wait = min(self.config.connect_timeout_s, max(0.0, deadline - time.monotonic()))
        end = time.monotonic() + wait
        try:
            ready = parent.poll(min(STOP_POLL_S, wait))
            while not ready and not self._stopping.is_set() and time.monotonic() < end:
                ready = parent.poll(min(STOP_POLL_S, max(0.0, end - time.monotonic())))
            msg = parent.recv_bytes() if ready else None
        except (EOFError, OSError):
            msg = b""
        if self._stopping.is_set():
            self.close()
            return f"{self.config.name}: stopped"
        if msg is None:
            self.close()
            return f"{self.config.name}: no answer within {wait:g} s"
        if not msg.startswith(b"J"):
            self.close()
            return f"{self.config.name}: the reader ended without a word (exit code {proc.exitcode})"
        info = json.loads(msg[1:])
        if info["kind"] != "hello":
            self.close()
            return info.get("message", f"{self.config.name}: the stream ended before it began")
        size = SensorSize(info["width"], info["height"])
        if self.sensor_size is not None and size != self.sensor_size:
            self.close()
            raise ValueError(
                f"{self.config.name} changed resolution from {self.sensor_size.width}×{self.sensor_size.height} "
                f"to {size.width}×{size.height}; start the command again"
            )
        self.sensor_size, self.camera_name = size, info["name"]
        self.counters.connects += 1
        self._inbox = queue.Queue()  # drained by a thread so the child never waits on a full pipe
        threading.Thread(target=_drain, args=(parent, self._inbox), daemon=True).start()
        self._set("live", f"{self.config.name} {size.width}×{size.height} {self.camera_name}")
        return None

    def connect(self, deadline_s: float | None = None) -> SensorSize:
        """Connect for the first time; the sensor's size. A ``ValueError`` with the reason when it fails
        (connection refused, no camera found, no event stream, no answer)."""
        deadline = time.monotonic() + (self.config.connect_timeout_s if deadline_s is None else deadline_s)
        why = self._start(deadline)
        if why is not None:
            self.counters.failed_connects += 1
            raise ValueError(why)
        return self.sensor_size

    def _reconnect(self, deadline: float) -> bool:
        """Try again with backoff until connected (True), or attempts or time run out (False)."""
        wait, failures = self.config.backoff_s, 0
        while time.monotonic() + wait < deadline:
            self._set("waiting", f"no events for {self.config.quiet_s:g} s; reconnecting in {wait:g} s")
            if self._stopping.wait(wait):
                return False
            if self._start(deadline) is None:
                return True
            failures += 1
            self.counters.failed_connects += 1
            if self.config.max_reconnects is not None and failures > self.config.max_reconnects:
                return False
            wait = min(2 * wait, self.config.backoff_max_s)
        return False

    def _deliver(self, raw: bytes, arrival_us: int, delivery_us: int) -> np.ndarray | None:
        ev = np.frombuffer(raw, dtype=EVENT_DTYPE, offset=1)
        if self._last_t is not None and ev.size and ev["t"][0] < self._last_t:
            keep = ev["t"] >= self._last_t
            self.counters.dropped_backwards += int(ev.size - keep.sum())
            ev = ev[keep]
        if ev.size == 0:
            return None
        self._last_t = int(ev["t"][-1])
        self.counters.events += int(ev.size)
        self.counters.batches += 1
        self.counters.add_lags(delivery_us - ev["t"], arrival_us - ev["t"])
        return ev

    def chunks(self, duration_s: float) -> Iterator[np.ndarray]:
        """Event arrays as they arrive, for ``duration_s`` wall seconds from now (after :meth:`connect`), or
        until the stream is gone and reconnection gave up; the child is killed at the end."""
        if self._conn is None:
            self.connect()
        deadline = time.monotonic() + duration_s
        try:
            while time.monotonic() < deadline and not self._stopping.is_set():
                try:
                    wait = min(self.config.quiet_s, max(1e-3, deadline - time.monotonic()))
                    arrival_us, msg = self._inbox.get(timeout=wait)
                except queue.Empty:
                    msg = None
                if (msg is None and time.monotonic() >= deadline) or self._stopping.is_set():
                    break
                if msg and msg[:1] == b"E":
                    ev = self._deliver(msg, arrival_us, _now_us())
                    if ev is not None:
                        yield ev
                    continue
                if msg and json.loads(msg[1:]).get("kind") == "error":
                    detail = json.loads(msg[1:])["message"]
                else:
                    detail = "quiet" if msg is None else "closed"
                self.counters.gaps += 1
                self._set("waiting", f"{self.config.name}: stream {detail}")
                if not self._reconnect(deadline):
                    break
        finally:
            self.close()
            self._set("ended", self.config.name)
