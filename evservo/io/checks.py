"""Checks shared by the readers: the file exists, is not empty, is under a size limit,
holds events of a sensor no larger than any event camera made, and of the sensor size the
caller expects. Each failure is a ``ValueError`` that names the file and the problem."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..events import SensorSize, validate_events
from .atomic import is_partial_name


def check_file(
    path: str | os.PathLike, max_bytes: int | None = None, what: str = "event file", allow_empty: bool = False
) -> int:
    """Return the size in bytes of ``path`` after checking it is a regular file (not an unfinished
    temporary one), non-empty (unless ``allow_empty``), of at most ``max_bytes`` bytes (``None``: no limit)."""
    path = Path(path)
    if max_bytes is not None and (not isinstance(max_bytes, (int, np.integer)) or max_bytes < 1):
        raise ValueError(f"max_bytes must be a positive integer number of bytes or None, got {max_bytes!r}")
    if is_partial_name(path):
        raise ValueError(
            f"{what} {path} is the unfinished temporary file of an interrupted write (a '.partial' name), "
            "not a recording; delete it and write the file again"
        )
    if not path.exists():
        raise ValueError(f"{what} {path} does not exist")
    if not path.is_file():
        raise ValueError(f"{what} {path} is not a regular file")
    size = path.stat().st_size
    if size == 0 and not allow_empty:
        raise ValueError(f"{what} {path} is empty (0 bytes)")
    if max_bytes is not None and size > max_bytes:
        raise ValueError(
            f"{what} {path} is {size:,} bytes, more than the limit max_bytes={int(max_bytes):,}; "
            "cut the recording shorter or raise the limit"
        )
    return size


MAX_SENSOR_SIDE_PX = 2048
"""Largest sensor width or height a file may declare (px). The largest event cameras on sale have
1280 columns (Sony/Prophesee IMX636 1280 × 720, Samsung DVS-Gen4 1280 × 960, per their data sheets);
2048 leaves room. The pipeline keeps about 60 bytes of state per pixel (its per-pixel maps), so the
limit bounds that state to about 250 MB; a file declaring 65535 × 65535 would ask for 250 GB."""


def check_sensor_limits(path: Path, found: SensorSize) -> SensorSize:
    """Refuse a declared sensor wider or taller than :data:`MAX_SENSOR_SIDE_PX` (a corrupt or hostile header)."""
    if found.width > MAX_SENSOR_SIDE_PX or found.height > MAX_SENSOR_SIDE_PX:
        raise ValueError(
            f"{path} declares a {found.width}×{found.height} sensor, larger than any event camera "
            f"(at most {MAX_SENSOR_SIDE_PX}×{MAX_SENSOR_SIDE_PX} px is read); the header is corrupt, "
            "or the events need a smaller sensor_size when written"
        )
    return found


def check_sensor_size(path: Path, found: SensorSize, expected: SensorSize | None) -> None:
    """Refuse a file whose sensor size differs from the one the caller expects."""
    if expected is not None and found != expected:
        raise ValueError(
            f"{path} holds events of a {found.width}×{found.height} sensor, but a "
            f"{expected.width}×{expected.height} sensor was asked for; pick a recording of that sensor "
            "or pass expected_sensor_size=None to accept any"
        )


def validate_in_file(
    events: np.ndarray, sensor_size: SensorSize, path: Path, last_t: int | None = None, first_index: int = 0
) -> np.ndarray:
    """:func:`validate_events` with the file's name and the event's index in the file (the chunk
    starts at ``first_index``) in the message; also checks that this chunk does not start before
    ``last_t`` (the previous chunk's last time)."""
    try:
        validate_events(events, sensor_size, first_index)
    except ValueError as err:
        problem = str(err).split("; sort with")[0].split("; build one with")[0]
        raise ValueError(f"{path}: {problem}{_FILE_FIX}") from None
    if last_t is not None and events.size and int(events["t"][0]) < last_t:
        raise ValueError(
            f"{path}: events go back in time at event {first_index} ({int(events['t'][0])} µs after {last_t} µs)"
            f"{_FILE_FIX}"
        )
    return events


_FILE_FIX = "; the file is corrupt or was written unsorted: export it again from its source"
