"""Serve a recording as DV's network output does (``dv.io.NetworkWriter``), at its own pace × ``speed``.

:func:`serve_events` stamps each event on this host's wall clock, as a DV camera does:
``t' = start + round((t − t0) / speed)`` µs, with ``t0`` the recording's first event and ``start`` the
wall-clock µs (Unix epoch) when the first client connected (or when serving began, with
``wait_client_s=None``) plus the time to convert the start of the recording to dv-processing (at most
:data:`PREBUILD_S`). The rest of the pass, then the next one, is converted while the stream waits for its
next batch, so that sending a batch is a shallow slice of one ``dv.EventStore`` per pass, not a Python loop
over its events (2.6-4.8 µs each here: that capped the stream near 0.4 Meps). A pass converted whole before
its clock starts (``prebuild_s``) can be offered at any rate. Events go out
in batches of ``batch_us`` µs of stamped time, each sent when the wall clock reaches its end, so a
receiver's lag (arrival − stamp) is the stream's true latency plus at most one batch. At ``speed`` 1 the
recording's Δt are kept exactly; at ``speed`` X they shrink X times (the scene as if it moved X times
faster). With ``loop`` the recording starts again, stamped anew, after the last batch.
The sensor size is the recording's.

``dv.io.NetworkWriter``'s destructor blocks, holding the GIL, while a client is still connected (tried
here), so :func:`serve_in_child` runs :func:`serve_events` in a child process (``spawn``) that ends with
``os._exit`` and is killed if the caller stops early (Ctrl-C, SIGTERM): the caller never freezes.
"""

from __future__ import annotations

import dataclasses
import multiprocessing
import os
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..events import SensorSize

PREBUILD_S = 0.5
"""The most the first pass's clock waits for its conversion (s; an assumption: well under a receiver's 2 s of
quiet that counts as a gap). ``evservo bench live`` waits for the whole pass, to offer it at any rate."""
PREBUILD_TRIES = 3
"""Attempts at converting a whole first pass before its clock starts (a loaded machine can make the estimate
short; each attempt after the first waits twice the time the last one took)."""
BUILD_STEP = 2000
"""Events converted to dv-processing at a time while the stream waits for its next batch."""
BUILD_SLACK_S = 0.0002
"""Conversion stops this long before the next batch is due (s): about one step of :data:`BUILD_STEP` events."""
PARENT_POLL_S = 0.5
"""How often the serving child looks whether its parent is still there (s)."""
DRAIN_TIMEOUT_S = 10.0
"""How long to wait for the writer's queue to empty before closing (s; only a stuck client takes it)."""


_KEPT: list = []
"""Writers kept alive until the process ends (:func:`serve_in_child` ends it with ``os._exit``)."""
LINGER_S = 0.5
"""Seconds to keep the connection open after the queue emptied: a client still reads the last packets then
(tried here: closing at once lost the last batch, and the writer's destructor then blocked)."""


@dataclass
class ServeCounters:
    """What was served: ``events``, ``batches`` written, ``loops`` completed, ``late_batches`` (written more
    than one batch late: the writer did not keep up), ``first_t_us``/``last_t_us`` (stamped µs)."""

    events: int = 0
    batches: int = 0
    loops: int = 0
    late_batches: int = 0
    first_t_us: int | None = None
    last_t_us: int | None = None


def _now_us() -> int:
    return time.time_ns() // 1000


class _Pass:
    """One pass of the recording stamped from ``start`` µs on, cut in batches (``lo``, ``hi``: event indices; ``due``:
    the wall-clock µs each is sent at), and converted to one ``dv.EventStore`` ahead of its clock by :meth:`build`:
    serving a batch is then a shallow slice of it (about 1 µs), not a Python loop over its events (2.6-4.8 µs
    each here, the streamer's old ceiling of about 0.2-0.4 Meps)."""

    def __init__(self, dv, events: np.ndarray, rel: np.ndarray, start: int, speed: float, batch_us: int) -> None:
        self.events = events
        self.stamps = start + np.rint(rel / speed).astype(np.int64)
        bins = (self.stamps - start) // batch_us
        cuts = np.flatnonzero(np.diff(bins)) + 1
        self.lo = np.concatenate(([0], cuts)).astype(np.int64)
        self.hi = np.concatenate((cuts, [events.size])).astype(np.int64)
        self.due = start + (bins[self.lo] + 1) * batch_us
        self.store = dv.EventStore()
        self.built = 0

    @property
    def done(self) -> bool:
        return self.built >= self.events.size

    def build(self, until_s: float | None = None, need: int = 0) -> None:
        """Convert events into the store, :data:`BUILD_STEP` at a time, until all are in or ``perf_counter()``
        passes ``until_s`` (None: no limit), and at least the first ``need``."""
        push, ev = self.store.push_back, self.events
        while not self.done and (self.built < need or until_s is None or time.perf_counter() < until_s):
            a, b = self.built, min(self.built + BUILD_STEP, ev.size)
            for t, x, y, p in zip(self.stamps[a:b].tolist(), ev["x"][a:b].tolist(), ev["y"][a:b].tolist(),
                                  (ev["p"][a:b] > 0).tolist()):  # fmt: skip
                push(t, x, y, p)
            self.built = b


def _build_time_s(events: np.ndarray) -> float:
    """About twice the time to convert ``events`` to dv-processing, as a probe measures it now, plus 50 ms (s)."""
    from .aedat4 import import_dv

    probe = _Pass(import_dv(), events[:BUILD_STEP], events["t"][:BUILD_STEP] - events["t"][0], 0, 1.0, 1000)
    t0 = time.perf_counter()
    probe.build()
    per_event_s = (time.perf_counter() - t0) / max(1, probe.events.size)
    return 2 * per_event_s * events.size + 0.05


def _wait_for_client(writer, wait_client_s: float) -> None:
    end = time.monotonic() + wait_client_s
    while writer.getClientCount() == 0:
        if time.monotonic() >= end:
            raise ValueError(f"no client connected within {wait_client_s:g} s; start `evservo live` or DV first")
        time.sleep(0.005)


def serve_events(
    events: np.ndarray,
    sensor_size: SensorSize,
    port: int,
    host: str = "127.0.0.1",
    speed: float = 1.0,
    loop: bool = False,
    wait_client_s: float | None = 60.0,
    batch_us: int = 1000,
    camera_name: str = "evservo-stream",
    on_ready: Callable[[], None] | None = None,
    should_stop: Callable[[ServeCounters], bool] | None = None,
    prebuild_s: float = PREBUILD_S,
) -> ServeCounters:
    """Serve ``events`` (sorted, :data:`~evservo.events.EVENT_DTYPE`) on ``host:port``; see the module docstring.

    ``wait_client_s`` (s): wait this long for the first client before the clock starts (None: start at once);
    ``batch_us`` (µs of stamped time per batch); ``on_ready()`` is called once the port listens;
    ``should_stop(counters)`` is asked after each batch; ``prebuild_s`` (s): the most the first pass's clock
    waits for its conversion (the rest is converted while the stream runs). Returns the counters once
    everything written has left the writer's queue (or :data:`DRAIN_TIMEOUT_S` passed). A ``ValueError`` for a
    port in use or bad values.
    """
    from .aedat4 import import_dv

    if not (isinstance(speed, (int, float)) and 0 < speed < float("inf")):
        raise ValueError(f"--speed must be a number > 0 (× the recording's own pace), got {speed!r}")
    if events.size == 0:
        raise ValueError("the recording holds no events; there is nothing to stream")
    dv = import_dv()
    stream = dv.io.Stream.EventStream(0, "events", camera_name, (sensor_size.width, sensor_size.height))
    try:
        writer = dv.io.NetworkWriter(host, int(port), stream)
    except Exception as exc:
        why = str(exc).split(" [")[0]  # boost's source location follows in brackets
        raise ValueError(f"cannot listen on {host}:{port} ({why}); pick a free --port") from None
    counters = ServeCounters()
    rel = events["t"] - events["t"][0]
    try:
        if on_ready is not None:
            on_ready()
        if wait_client_s is not None:
            _wait_for_client(writer, wait_client_s)
        estimate_s = _build_time_s(events)
        whole = prebuild_s >= estimate_s  # the first pass converted whole before its clock starts
        margin_s = min(estimate_s, prebuild_s)
        for _ in range(PREBUILD_TRIES):
            start = _now_us() + int(margin_s * 1e6)
            current = _Pass(dv, events, rel, start, speed, batch_us)
            t0 = time.perf_counter()
            current.build(until_s=None if whole else t0 + margin_s)  # the first pass (or its start) before its clock
            if not whole or _now_us() < start:
                break
            margin_s = min(prebuild_s, 2 * (time.perf_counter() - t0) + 0.05)  # the estimate was short: again
        nxt = None
        while True:
            for j in range(current.lo.size):
                lo, hi, due = int(current.lo[j]), int(current.hi[j]), int(current.due[j])
                current.build(need=hi)  # only when conversion fell behind (then this batch is late)
                if loop and nxt is None:  # the next pass follows this one's last batch
                    nxt = _Pass(dv, events, rel, int(current.due[-1]) + batch_us, speed, batch_us)
                # convert ahead (the rest of this pass, then the next) while this one waits for its batch
                until = time.perf_counter() + (due - _now_us()) / 1e6 - BUILD_SLACK_S
                (current if not current.done or nxt is None else nxt).build(until_s=until)
                ahead = due - _now_us()
                if ahead > 0:
                    time.sleep(ahead / 1e6)
                elif -ahead > batch_us:
                    counters.late_batches += 1
                writer.writeEvents(current.store.slice(lo, hi - lo))  # a shallow slice: no per-event work here
                counters.events += hi - lo
                counters.batches += 1
                if counters.first_t_us is None:
                    counters.first_t_us = int(current.stamps[lo])
                counters.last_t_us = int(current.stamps[hi - 1])
                if should_stop is not None and should_stop(counters):
                    return counters
            counters.loops += 1
            if not loop:
                return counters
            nxt.build()  # what the idle time of the pass did not convert (late batches count it)
            current, nxt = nxt, None
    finally:
        end = time.monotonic() + DRAIN_TIMEOUT_S
        while writer.getQueuedPacketCount() > 0 and time.monotonic() < end:
            time.sleep(0.005)
        time.sleep(LINGER_S)
        _KEPT.append(writer)  # never destroyed here: its destructor blocks while a client is connected


def _exit_with_parent(parent_pid: int) -> None:
    """Child side, a daemon thread: end this process when the parent is gone (killed outright, SIGKILL: its
    ``finally`` that kills us never ran; tried here, the orphan went on serving a looping stream for good)."""
    while os.getppid() == parent_pid:
        time.sleep(PARENT_POLL_S)
    os._exit(1)


def _serve_child(conn, events_path: str, sensor: tuple[int, int], port: int, host: str, kwargs: dict) -> None:
    """Child process: read the events (.npz), serve them, report ``ready`` and ``done``; then ``os._exit``."""
    import threading

    threading.Thread(target=_exit_with_parent, args=(kwargs.pop("_parent_pid"),), daemon=True).start()
    code = 0
    try:
        from .npz import read_npz

        events, _ = read_npz(events_path)
        c = serve_events(events, SensorSize(*sensor), port, host, on_ready=lambda: conn.send(("ready", None)), **kwargs)
        conn.send(("done", dataclasses.asdict(c)))
    except ValueError as exc:
        conn.send(("error", str(exc)))
    except Exception as exc:
        conn.send(("error", f"the stream failed: {type(exc).__name__}: {exc}"))
        code = 1
    finally:
        os._exit(code)


def serve_in_child(
    events: np.ndarray,
    sensor_size: SensorSize,
    port: int,
    host: str = "127.0.0.1",
    on_ready: Callable[[], None] | None = None,
    **kwargs,
) -> ServeCounters:
    """:func:`serve_events` in a child process (see the module docstring); same arguments and result.
    The child is killed when this returns or raises (also on ``KeyboardInterrupt``)."""
    import tempfile

    from .npz import write_npz

    ctx = multiprocessing.get_context("spawn")
    with tempfile.TemporaryDirectory(prefix="evservo-stream-") as tmp:
        path = os.path.join(tmp, "events.npz")
        write_npz(path, events, sensor_size)
        parent, child = ctx.Pipe(duplex=False)
        proc = ctx.Process(
            target=_serve_child,
            args=(
                child,
                path,
                (sensor_size.width, sensor_size.height),
                port,
                host,
                {**kwargs, "_parent_pid": os.getpid()},
            ),
            daemon=True,
        )
        proc.start()
        child.close()
        try:
            while True:
                try:
                    kind, payload = parent.recv()
                except EOFError:
                    raise ValueError(f"the stream's process ended without a word (exit code {proc.exitcode})") from None
                if kind == "ready" and on_ready is not None:
                    on_ready()
                elif kind == "done":
                    return ServeCounters(**payload)
                elif kind == "error":
                    raise ValueError(payload)
        finally:
            if proc.is_alive():
                proc.kill()
            proc.join(5.0)
            parent.close()
