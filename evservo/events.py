"""Events: the one structured dtype of the project, validation, and packets.

An event is ``(t, x, y, p)``:

- ``t``  int64, microseconds (µs) on the sensor's clock;
- ``x``  uint16, pixel column, 0 at the left;
- ``y``  uint16, pixel row, 0 at the top;
- ``p``  int8, polarity, 1 = ON (brighter), 0 = OFF (darker) — the paper's convention.

Field names match tonic's, so arrays pass to tonic and back by name. Arrays are
sorted by ``t`` (non-decreasing). The sensor size is always passed explicitly as
``SensorSize(width, height)``; it is never inferred from the data.

Time conversion between simulation seconds (float) and event time (int µs) lives
here and nowhere else: :func:`seconds_to_us`, :func:`us_to_seconds`.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

EVENT_DTYPE = np.dtype([("t", "<i8"), ("x", "<u2"), ("y", "<u2"), ("p", "i1")])
"""The event dtype: t (µs, int64), x (column), y (row) as uint16, p (1 ON, 0 OFF) as int8."""

ON: int = 1
OFF: int = 0


@dataclass(frozen=True)
class SensorSize:
    """Pixel array size: ``width`` columns (x) by ``height`` rows (y)."""

    width: int
    height: int

    def __post_init__(self) -> None:
        for name in ("width", "height"):
            value = getattr(self, name)
            if not isinstance(value, (int, np.integer)) or not 0 < int(value) <= 65535:
                raise ValueError(f"SensorSize.{name} must be an integer in 1..65535, got {value!r}")

    @property
    def shape(self) -> tuple[int, int]:
        """Image array shape ``(height, width)``, row-major, as numpy and OpenCV use."""
        return (self.height, self.width)


DVS128 = SensorSize(128, 128)
"""The DVS128's pixel array: 128 × 128."""


def seconds_to_us(seconds: float | np.ndarray) -> np.ndarray | int:
    """Simulation time in seconds → event time in integer µs (rounded to nearest, ties to even)."""
    if isinstance(seconds, float) and abs(seconds) < 9e12:  # the loop's scalar, without numpy's overhead
        return int(round(seconds * 1e6))  # round() and np.rint both round half to even
    us = np.rint(np.asarray(seconds, dtype=np.float64) * 1e6).astype(np.int64)
    return int(us) if us.ndim == 0 else us


def us_to_seconds(us: int | np.ndarray) -> float | np.ndarray:
    """Event time in integer µs → simulation time in float seconds."""
    s = np.asarray(us, dtype=np.float64) * 1e-6
    return float(s) if s.ndim == 0 else s


def empty_events() -> np.ndarray:
    """A zero-length event array of :data:`EVENT_DTYPE`."""
    return np.zeros(0, dtype=EVENT_DTYPE)


def make_events(t, x, y, p, sensor_size: SensorSize) -> np.ndarray:
    """Build a validated event array from four equal-length sequences.

    ``t`` in µs (integers), ``x``/``y`` in pixels inside ``sensor_size``, ``p`` in {0, 1}.
    Raises ``ValueError`` naming the offending field when anything is out of range.
    """
    arrays = {name: np.asarray(v) for name, v in zip("txyp", (t, x, y, p))}
    lengths = {name: a.shape for name, a in arrays.items()}
    if any(a.ndim != 1 for a in arrays.values()) or len({a.shape[0] for a in arrays.values()}) != 1:
        raise ValueError(f"make_events needs four 1-D sequences of equal length, got shapes {lengths}")
    for name, a in arrays.items():
        if a.size and not np.issubdtype(a.dtype, np.integer):
            if not np.all(np.isfinite(a)) or not np.all(a == np.round(a)):
                raise ValueError(f"event field '{name}' must hold whole numbers, got dtype {a.dtype}")
    out = np.empty(arrays["t"].shape[0], dtype=EVENT_DTYPE)
    for name in ("x", "y"):
        a = arrays[name]
        if a.size and (a.min() < 0 or a.max() > 65535):
            raise ValueError(f"event field '{name}' must be in 0..{65535}, got range {a.min()}..{a.max()}")
    out["t"] = arrays["t"]
    out["x"] = arrays["x"]
    out["y"] = arrays["y"]
    pol = arrays["p"]
    if pol.size and not np.all(np.isin(pol, (0, 1))):
        raise ValueError("event field 'p' must be 1 (ON) or 0 (OFF); convert ±1 polarity with (p > 0)")
    out["p"] = pol
    validate_events(out, sensor_size)
    return out


def validate_events(events: np.ndarray, sensor_size: SensorSize, first_index: int = 0) -> np.ndarray:
    """Check dtype, time order, coordinates and polarity; return ``events`` unchanged.

    Raises ``ValueError`` naming what is wrong, the first offending event (its index plus
    ``first_index``, for a chunk of a longer stream) and how to fix it.
    """
    if not isinstance(events, np.ndarray) or events.dtype != EVENT_DTYPE:
        got = getattr(events, "dtype", type(events).__name__)
        raise ValueError(
            f"events must be a numpy array of evservo.events.EVENT_DTYPE {EVENT_DTYPE.descr}, got {got}; "
            "build one with evservo.events.make_events(t, x, y, p, sensor_size)"
        )
    if events.ndim != 1:
        raise ValueError(f"events must be a 1-D array, got shape {events.shape}")
    if events.size == 0:
        return events
    t = events["t"]
    if np.any(t[1:] < t[:-1]):
        i = int(np.argmax(t[1:] < t[:-1]))
        raise ValueError(
            f"events must be sorted by time 't': event {first_index + i + 1} at {t[i + 1]} µs comes after {t[i]} µs; "
            "sort with events[np.argsort(events['t'], kind='stable')]"
        )
    size = f"{sensor_size.width}×{sensor_size.height}"
    for field, limit, what in (("x", sensor_size.width, "column"), ("y", sensor_size.height, "row")):
        bad = events[field] >= limit
        if np.any(bad):
            i = int(np.argmax(bad))
            raise ValueError(
                f"event {what} '{field}' must be in 0..{limit - 1} for a {size} sensor, "
                f"got {int(events[field][i])} at event {first_index + i}"
            )
    pol = events["p"]
    bad = (pol < 0) | (pol > 1)
    if np.any(bad):
        i = int(np.argmax(bad))
        raise ValueError(f"event polarity 'p' must be 1 (ON) or 0 (OFF), got {int(pol[i])} at event {first_index + i}")
    return events


def packets_by_time(events: np.ndarray, period_us: int, start_us: int | None = None) -> Iterator[np.ndarray]:
    """Cut a sorted stream into consecutive packets of ``period_us`` µs.

    Packet k holds the events with ``start + k·period <= t < start + (k+1)·period``;
    ``start_us`` defaults to the first event's time. Empty packets inside the stream are
    yielded too (a quiet millisecond is a normal packet). Packets are views, not copies.
    """
    if period_us <= 0:
        raise ValueError(f"packet period_us must be > 0 µs, got {period_us}")
    if events.size == 0:
        return
    start = int(events["t"][0]) if start_us is None else int(start_us)
    end = int(events["t"][-1])
    edges = np.arange(start, end + period_us + 1, period_us, dtype=np.int64)
    cuts = np.searchsorted(events["t"], edges, side="left")
    for a, b in zip(cuts[:-1], cuts[1:]):
        yield events[a:b]


def split_at(events: np.ndarray, cut_indices) -> list[np.ndarray]:
    """Cut a stream at the given event indices (for tests of packet-boundary independence)."""
    return np.split(events, np.asarray(cut_indices, dtype=np.int64))


def concatenate(packets) -> np.ndarray:
    """Join packets back into one stream (an empty list gives an empty stream)."""
    packets = list(packets)
    return np.concatenate(packets) if packets else empty_events()
