"""Cutting a recording into packets on its own clock, in time and memory proportional to its events.

With ``t0`` the first event's time, packet k holds ``t0 + k·packet_us <= t < t0 + (k+1)·packet_us``
and ends at ``t0 + (k+1)·packet_us``. Every packet that holds events is run, and after it the quiet
packets up to the next busy one — but at most ``quiet_packets`` of them: enough for the pipeline to
settle (clusters expire, the AVF and the Δt histogram age out), then the plan jumps to the next
busy packet. A recording with a gap of an hour (or a timestamp of 2⁶² µs, or a hundred 32-bit
wraps) is therefore a few quiet packets, not billions of them; the packet index ``k`` still counts
on the recording's clock, so windows and times stay where they were.

:func:`packet_plan` plans a whole array (the app's replay); :func:`iter_packets` streams chunks of
any size and gives the same packets (the command line's replay).
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator

import numpy as np

DEFAULT_MAX_QUIET_US = 1_000_000
"""Quiet time run after the last event before a gap is skipped (µs). An assumption: longer than the
default pipeline's longest memory (the 300 ms Δt-histogram window, the 150 ms cluster lifetime, the
50 ms AVF window: :mod:`evservo.pipeline.config`), so that everything has aged out before the jump."""
MAX_ABS_TIME_US = 2**62
"""Largest |timestamp| the packet arithmetic accepts (µs, about 146,000 years): beyond it ``t0 + k·packet_us``
could overflow int64. A timestamp out there is a corrupt file."""


def _check_packet_us(packet_us: int, max_quiet_us: int) -> int:
    for name, v in (("packet_us", packet_us), ("max_quiet_us", max_quiet_us)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < (1 if name == "packet_us" else 0):
            raise ValueError(
                f"{name} must be a whole number of µs ({'> 0' if name == 'packet_us' else '>= 0'}), got {v!r}"
            )
    return int(max_quiet_us) // int(packet_us)


def _check_times(t: np.ndarray, where: str, t0: int | None = None) -> None:
    """|t| and the span from ``t0`` within :data:`MAX_ABS_TIME_US`, so that no int64 sum overflows."""
    if not t.size:
        return
    lo, hi = int(t[0]), int(t[-1])
    bad = lo if lo < -MAX_ABS_TIME_US else hi if hi > MAX_ABS_TIME_US else None
    if bad is None and t0 is not None and hi - t0 > MAX_ABS_TIME_US:
        bad = hi
    if bad is not None:
        raise ValueError(
            f"{where}: a timestamp of {bad} µs lies beyond 2**62 µs (146,000 years) of the clock or of the first "
            "event: the file's timestamps are corrupt; cut the recording before it"
        )


def packet_plan(k_events: np.ndarray, quiet_packets: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The packets to run for events whose packet indices are ``k_events`` (sorted, int64).

    Returns ``(k, start, stop)``: packet ``k[j]`` holds events ``start[j]:stop[j]``. Busy packets in
    order, each followed by up to ``quiet_packets`` empty ones (fewer when the next busy packet comes
    sooner); nothing after the last busy packet. Length at most ``busy × (quiet_packets + 1)``.
    """
    k_events = np.asarray(k_events, dtype=np.int64)
    if k_events.size == 0:
        empty = np.zeros(0, np.int64)
        return empty, empty, empty
    first = np.concatenate(([0], np.flatnonzero(np.diff(k_events)) + 1))
    busy = k_events[first]
    last = np.append(first[1:], k_events.size)
    quiet = np.minimum(np.diff(busy) - 1, quiet_packets)
    lengths = 1 + np.append(quiet, 0)
    owner = np.repeat(np.arange(busy.size), lengths)
    offset = np.arange(int(lengths.sum()), dtype=np.int64) - np.repeat(np.cumsum(lengths) - lengths, lengths)
    k = busy[owner] + offset
    start = np.where(offset == 0, first[owner], last[owner])
    return k, start, last[owner]


def plan_for_times(t: np.ndarray, packet_us: int, max_quiet_us: int = DEFAULT_MAX_QUIET_US, where: str = "events"):
    """:func:`packet_plan` of the whole time array ``t`` (µs, sorted): ``(t0, k, start, stop)``."""
    quiet = _check_packet_us(packet_us, max_quiet_us)
    if t.size == 0:
        return None, *packet_plan(np.zeros(0, np.int64), quiet)
    t0 = int(t[0])
    _check_times(t, where, t0)
    return t0, *packet_plan((t - t0) // packet_us, quiet)


def iter_packets(
    chunks: Iterable[np.ndarray], packet_us: int, max_quiet_us: int = DEFAULT_MAX_QUIET_US, where: str = "events"
) -> Iterator[tuple[int, np.ndarray, int]]:
    """Cut a stream of time-sorted chunks into packets ``(k, events, t_end_us)`` as planned above.

    Chunk boundaries do not matter: the last busy packet of a chunk is held back until the next
    chunk shows whether it goes on, and the quiet packets after it are planned then. ``where`` names
    the stream in errors.
    """
    quiet = _check_packet_us(packet_us, max_quiet_us)
    t0 = None
    held = None  # (k, events) of the last busy packet seen
    for chunk in chunks:
        if chunk.size == 0:
            continue
        if t0 is None:
            t0 = int(chunk["t"][0])
        _check_times(chunk["t"], where, t0)
        k_new = (chunk["t"] - t0) // packet_us
        if held is None:
            buf, k_all = chunk, k_new
        else:
            buf = np.concatenate((held[1], chunk))
            k_all = np.concatenate((np.full(held[1].size, held[0], np.int64), k_new))
        ks, starts, stops = packet_plan(k_all, quiet)
        for j in range(ks.size - 1):
            k = int(ks[j])
            yield k, buf[starts[j] : stops[j]], t0 + (k + 1) * packet_us
        held = (int(ks[-1]), buf[starts[-1] : stops[-1]])
    if held is not None:
        yield held[0], held[1], t0 + (held[0] + 1) * packet_us
