"""Noise filters: background activity, the paper's windowed median, and a pass-through.

Every filter consumes packets in time order and keeps its state between calls, so the
events it outputs are the same whatever the packet boundaries. Common interface:

- ``process(events) -> events``: a subset of the input (:data:`EVENT_DTYPE`, order kept);
  the median filter may hold events back until their window is complete;
- ``flush() -> events``: what is still held back (end of stream); empty for filters
  that hold nothing;
- ``reset()``: forget all state (a new stream);
- ``delay_us``: the longest a kept event can be held back by the filter, in µs.

:func:`make_filter` builds one from a :class:`~evservo.pipeline.config.FilterConfig`.
Pixel coordinates are event pixels (``x`` column, ``y`` row, origin top-left), times µs.
"""

from __future__ import annotations

from typing import Protocol

import cv2
import numba
import numpy as np
from numba import njit

from ..events import EVENT_DTYPE, SensorSize, empty_events, validate_events
from .config import FILTER_KINDS, FilterConfig

_NEVER_US = np.iinfo(np.int64).min // 4
"""Time-map value of a pixel that has not fired: far enough back that no event is supported by it."""


class EventFilter(Protocol):
    delay_us: int

    def process(self, events: np.ndarray) -> np.ndarray: ...

    def flush(self) -> np.ndarray: ...

    def reset(self) -> None: ...


def _check_dtype(events: np.ndarray) -> None:
    if not isinstance(events, np.ndarray) or events.dtype != EVENT_DTYPE or events.ndim != 1:
        validate_events(events, SensorSize(1, 1))  # raises the project's dtype/shape message


def _whole_positive_us(owner: str, name: str, value) -> int:
    if (
        isinstance(value, bool)
        or not isinstance(value, (int, float, np.integer, np.floating))
        or not value > 0
        or int(value) != value
    ):
        raise ValueError(f"{owner}.{name} must be a whole number of µs > 0, got {value!r}")
    return int(value)


_EVENT_RECORD = numba.from_dtype(EVENT_DTYPE)
_I8 = numba.types.int64


@njit(
    numba.types.Tuple((_I8, _I8, _I8, _I8))(_EVENT_RECORD[:], _I8[:, ::1], _I8, _I8, _EVENT_RECORD[:]),
    cache=True,
    nogil=True,
)
def _background_activity_kernel(events, time_map, correlation_us, previous_t, out):
    """Copy the supported events to ``out``; return (kept, last time, error, error_index).

    Works on the structured arrays directly: numba dispatches them faster than field
    views and copies records faster than numpy's fancy indexing. ``time_map`` is padded
    by one pixel on every side (row y+1, column x+1 holds pixel (x, y)); the padding
    never fires. Error 1: a pixel outside the sensor; 2: time goes back. The input is
    checked before any state changes, so an error leaves the filter as it was.
    """
    n = events.shape[0]
    height = time_map.shape[0] - 2
    width = time_map.shape[1] - 2
    last = previous_t
    for i in range(n):
        if events[i].x >= width or events[i].y >= height:
            return 0, previous_t, 1, i
        if events[i].t < last:
            return 0, previous_t, 2, i
        last = events[i].t
    kept = 0
    for i in range(n):
        r = np.int64(events[i].y) + 1
        c = np.int64(events[i].x) + 1
        ti = events[i].t
        up = max(time_map[r - 1, c - 1], time_map[r - 1, c], time_map[r - 1, c + 1])
        mid = max(time_map[r, c - 1], time_map[r, c + 1])
        down = max(time_map[r + 1, c - 1], time_map[r + 1, c], time_map[r + 1, c + 1])
        newest_neighbour = max(up, max(mid, down))
        time_map[r, c] = ti
        if ti - newest_neighbour < correlation_us:
            out[kept] = events[i]
            kept += 1
    return kept, last, 0, 0


class BackgroundActivityFilter:
    """Keep an event when one of its 8 neighbours fired less than ``correlation_time_us`` before it.

    Same rule as dv-processing's ``dv.noise.BackgroundActivityNoiseFilter``: the pixel's
    own earlier events do not support it; the test is strict (``t - t_neighbour <
    correlation_time_us``); every event, kept or not, updates its pixel's last time;
    polarity is ignored. One difference: dv-processing's time map starts at 0 µs, so in
    the first ``correlation_time_us`` of a clock starting at 0 every event counts as
    supported; here a pixel that has not fired supports nothing. Output is delayed by 0 µs.
    """

    delay_us = 0

    def __init__(self, sensor_size: SensorSize, correlation_time_us: int) -> None:
        if not isinstance(sensor_size, SensorSize):
            raise ValueError(f"sensor_size must be an evservo.events.SensorSize, got {sensor_size!r}")
        self.sensor_size = sensor_size
        self.correlation_time_us = correlation_time_us
        self._time_map = np.empty((sensor_size.height + 2, sensor_size.width + 2), dtype=np.int64)
        self.reset()

    @property
    def correlation_time_us(self) -> int:
        """Correlation time (µs); may be changed between packets without losing state."""
        return self._correlation_us

    @correlation_time_us.setter
    def correlation_time_us(self, value: int) -> None:
        self._correlation_us = _whole_positive_us("BackgroundActivityFilter", "correlation_time_us", value)

    def reset(self) -> None:
        self._time_map.fill(_NEVER_US)
        self._last_t = _NEVER_US

    def process(self, events: np.ndarray) -> np.ndarray:
        _check_dtype(events)
        n = events.shape[0]
        if n == 0:
            return events
        out = np.empty(n, dtype=EVENT_DTYPE)
        kept, self._last_t, error, i = _background_activity_kernel(
            events, self._time_map, self._correlation_us, self._last_t, out
        )
        if error:
            self._raise_bad_event(events, error, i)
        out.resize(kept, refcheck=False)  # shrink in place: `out` is ours alone, nothing else refers to it
        return out

    def flush(self) -> np.ndarray:
        return empty_events()

    def _raise_bad_event(self, events: np.ndarray, error: int, i: int) -> None:
        if error == 2:
            before = int(events["t"][i - 1]) if i else self._last_t
            raise ValueError(
                f"BackgroundActivityFilter: event {i} at t={int(events['t'][i])} µs is earlier than the one before "
                f"({before} µs); feed packets in time order, or call reset() to start a new stream"
            )
        validate_events(events, self.sensor_size)  # names the coordinate out of range
        raise AssertionError("unreachable")


def background_activity_filter(events: np.ndarray, sensor_size: SensorSize, correlation_time_us: int) -> np.ndarray:
    """Functional form: filter one whole stream from a fresh state."""
    return BackgroundActivityFilter(sensor_size, correlation_time_us).process(events)


def _median_keep_mask(events: np.ndarray, sensor_size: SensorSize, kernel_px: int) -> np.ndarray:
    """Which events of one window survive the median filter of the window's event-count image.

    The median of a k × k patch of counts (k*k odd, counts >= 0) is non-zero exactly when
    more than half of the patch's pixels are non-zero, so the 0/1 occupancy image gives
    the same kept set as the count image, without any count overflow. OpenCV's median
    replicates the image border.
    """
    occupied = np.zeros(sensor_size.shape, dtype=np.uint8)
    occupied[events["y"], events["x"]] = 1
    survives = cv2.medianBlur(occupied, kernel_px)
    return survives[events["y"], events["x"]] != 0


class MedianFilter:
    """The paper's filter: per window of ``window_us`` µs, median-filter the event-count image.

    Windows are aligned to multiples of ``window_us`` (window k holds ``k·w <= t < (k+1)·w``).
    An event is kept when the ``kernel_px`` × ``kernel_px`` median of its window's count
    image is non-zero at its pixel (both polarities count). Kept events of a window are
    emitted once the window is complete, i.e. when an event at or after the window's end
    arrives, or when ``process(..., now_us)`` says the stream is complete up to ``now_us``.
    Delay: an event waits until its window ends (at most ``window_us``, the
    :attr:`delay_us`), plus, without ``now_us``, until the next later window's first event.
    ``flush()`` emits the last, partial window at the end of a stream.
    """

    def __init__(self, sensor_size: SensorSize, window_us: int, kernel_px: int) -> None:
        if not isinstance(sensor_size, SensorSize):
            raise ValueError(f"sensor_size must be an evservo.events.SensorSize, got {sensor_size!r}")
        if kernel_px not in (3, 5):
            raise ValueError(
                f"MedianFilter.kernel_px must be 3 or 5 (an odd square kernel OpenCV supports), got {kernel_px!r}"
            )
        self.sensor_size = sensor_size
        self.window_us = _whole_positive_us("MedianFilter", "window_us", window_us)
        self.kernel_px = int(kernel_px)
        self.delay_us = self.window_us
        self.reset()

    def reset(self) -> None:
        self._pending = empty_events()
        self._closed_until_us: int | None = None  # every window ending at or before this is emitted

    def process(self, events: np.ndarray, now_us: int | None = None) -> np.ndarray:
        """Take a packet; return the kept events of the windows it completes.

        ``now_us`` (optional): no later packet holds an event with ``t < now_us``, so
        windows ending at or before it are complete and emitted now.
        """
        validate_events(events, self.sensor_size)
        if events.size and self._closed_until_us is not None and int(events["t"][0]) < self._closed_until_us:
            raise ValueError(
                f"MedianFilter: event at t={int(events['t'][0])} µs falls in a window already emitted (up to "
                f"{self._closed_until_us} µs); feed packets in time order, never before a previous now_us or flush()"
            )
        if events.size and self._pending.size and events["t"][0] < self._pending["t"][-1]:
            raise ValueError("MedianFilter: packets must come in time order; call reset() to start a new stream")
        stream = np.concatenate((self._pending, events)) if self._pending.size else events
        horizon = None if stream.size == 0 else int(stream["t"][-1]) // self.window_us * self.window_us
        if now_us is not None:
            now_horizon = int(now_us) // self.window_us * self.window_us
            horizon = now_horizon if horizon is None else max(horizon, now_horizon)
        if horizon is None:
            return empty_events()
        cut = int(np.searchsorted(stream["t"], horizon, side="left"))
        self._pending = stream[cut:].copy()
        if self._closed_until_us is None or horizon > self._closed_until_us:
            self._closed_until_us = horizon
        return self._filter_windows(stream[:cut])

    def flush(self) -> np.ndarray:
        """Emit the held-back (partial) window; later events must lie in later windows."""
        done = self._pending
        self._pending = empty_events()
        if done.size:
            self._closed_until_us = (int(done["t"][-1]) // self.window_us + 1) * self.window_us
        return self._filter_windows(done)

    def _filter_windows(self, events: np.ndarray) -> np.ndarray:
        if events.size == 0:
            return empty_events()
        window = events["t"] // self.window_us
        starts = np.flatnonzero(np.diff(window)) + 1
        keep = np.empty(events.size, dtype=bool)
        for a, b in zip(np.concatenate(([0], starts)), np.concatenate((starts, [events.size]))):
            keep[a:b] = _median_keep_mask(events[a:b], self.sensor_size, self.kernel_px)
        return events[keep]


def median_filter(events: np.ndarray, sensor_size: SensorSize, window_us: int, kernel_px: int) -> np.ndarray:
    """Functional form: median-filter a whole stream, its last partial window included."""
    f = MedianFilter(sensor_size, window_us, kernel_px)
    return np.concatenate((f.process(events), f.flush()))


class PassThroughFilter:
    """Keeps every event (``kind = "none"``); no state, no delay."""

    delay_us = 0

    def process(self, events: np.ndarray) -> np.ndarray:
        _check_dtype(events)
        return events

    def flush(self) -> np.ndarray:
        return empty_events()

    def reset(self) -> None:
        pass


def make_filter(cfg: FilterConfig, sensor_size: SensorSize) -> EventFilter:
    """Build the filter that ``cfg.kind`` names, with ``cfg``'s parameters, for ``sensor_size``."""
    if not isinstance(cfg, FilterConfig):
        raise ValueError(f"make_filter needs an evservo.pipeline.config.FilterConfig, got {type(cfg).__name__}")
    if cfg.kind == "background_activity":
        return BackgroundActivityFilter(sensor_size, cfg.correlation_time_us)
    if cfg.kind == "median":
        return MedianFilter(sensor_size, cfg.median_window_us, cfg.median_kernel_px)
    if cfg.kind == "none":
        return PassThroughFilter()
    raise ValueError(f"FilterConfig.kind must be one of {FILTER_KINDS}, got {cfg.kind!r}")
