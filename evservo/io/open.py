"""One entry point for event files: pick the reader by content, the writer by suffix.

:func:`open_events` looks at the first bytes of a file, not at its name, so a recording
renamed to the wrong suffix still opens (content wins). Known formats:

- ``aedat2``: jAER AEDAT 2.0 of a DVS128, first line ``#!AER-DAT2.0`` (read only);
- ``aedat4``: iniVation AEDAT 4.0, ``#!AER-DAT4.0`` (needs dv-processing);
- ``npz``: evservo's own ``.npz``, a zip archive (``PK\\x03\\x04``).

:func:`write_events` picks the writer by the suffix of the name: ``.aedat4`` or ``.npz``.
Every writer is atomic (:mod:`evservo.io.atomic`).

For uploads, pass ``max_bytes`` (and ``expected_sensor_size=DVS128`` when the app needs a
DVS128 stream): both are checked when the file is opened, before any event is decoded.
AEDAT4 has no checksums and dv-processing can hang on a corrupt packet, so a server
should read untrusted AEDAT4 uploads in a worker process with a timeout.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..events import DVS128, SensorSize, empty_events
from .aedat2 import iter_aedat2, read_aedat2_header
from .aedat4 import MAGIC as AEDAT4_MAGIC
from .aedat4 import iter_aedat4, read_aedat4_sensor_size, write_aedat4
from .checks import check_file, check_sensor_size
from .npz import ZIP_MAGIC, read_npz, read_npz_info, write_npz

AEDAT2_MAGIC = b"#!AER-DAT2.0"
FORMATS = {
    "aedat2": "AEDAT 2.0 (jAER DVS128, starts with '#!AER-DAT2.0')",
    "aedat4": "AEDAT 4.0 (iniVation DV, starts with '#!AER-DAT4.0')",
    "npz": "evservo .npz (a zip archive, starts with 'PK\\x03\\x04')",
}
"""Readable formats by name, with how they are recognised."""
WRITERS = {".aedat4": write_aedat4, ".npz": write_npz}
"""Writers by file suffix."""
DEFAULT_CHUNK_EVENTS = 100_000


def detect_format(path: str | os.PathLike, max_bytes: int | None = None) -> str:
    """The format name (a key of :data:`FORMATS`) of ``path``, from its first bytes.

    Raises ``ValueError`` naming the file for a missing or empty file, one over
    ``max_bytes``, or content of no known format.
    """
    path = Path(path)
    check_file(path, max_bytes)
    with open(path, "rb") as f:
        head = f.read(16)
    if head.startswith(AEDAT2_MAGIC):
        return "aedat2"
    if head.startswith(AEDAT4_MAGIC):
        return "aedat4"
    if head.startswith(ZIP_MAGIC):
        return "npz"
    known = "; ".join(FORMATS.values())
    if head.startswith(b"#!AER-DAT"):
        version = head[len(b"#!AER-DAT") :].split(b"\r")[0].split(b"\n")[0]
        raise ValueError(
            f"{path} is AEDAT version {version.decode('latin-1')!r}, which is not supported; known: {known}"
        )
    raise ValueError(f"{path} is of no known event format (it starts with {head!r}); known: {known}")


@dataclass(frozen=True)
class EventSource:
    """An opened event file: what it holds and how to stream it.

    ``format`` is a key of :data:`FORMATS`; ``sensor_size`` comes from the file (DVS128 for
    AEDAT 2.0); ``n_events`` is known without reading for aedat2 and npz (else None).
    Iterating (or :meth:`chunks`) reads the file again from the start each time, yielding
    validated :data:`~evservo.events.EVENT_DTYPE` arrays of up to ``chunk_events`` events.
    """

    path: Path
    format: str
    sensor_size: SensorSize
    chunk_events: int
    n_events: int | None
    max_bytes: int | None = None

    def chunks(self) -> Iterator[np.ndarray]:
        """Stream the events in time order, chunk by chunk."""
        if self.format == "aedat2":
            check_file(self.path, self.max_bytes)
            yield from iter_aedat2(self.path, self.chunk_events)
        elif self.format == "aedat4":
            yield from iter_aedat4(self.path, self.chunk_events, self.sensor_size, self.max_bytes)
        else:
            events, _ = read_npz(self.path, self.max_bytes)
            for start in range(0, events.size, self.chunk_events):
                yield events[start : start + self.chunk_events]

    def __iter__(self) -> Iterator[np.ndarray]:
        return self.chunks()

    def read(self) -> np.ndarray:
        """All events in one array."""
        parts = list(self.chunks())
        return np.concatenate(parts) if parts else empty_events()


def open_events(
    path: str | os.PathLike,
    chunk_events: int = DEFAULT_CHUNK_EVENTS,
    expected_sensor_size: SensorSize | None = None,
    max_bytes: int | None = None,
) -> EventSource:
    """Open an event file of any known format, recognised by content.

    Checks now (each a ``ValueError`` naming the file): it exists, is not empty, is at
    most ``max_bytes`` bytes (``None``: no limit), has a known and intact header, and its
    sensor size equals ``expected_sensor_size`` (``None``: any). A truncated AEDAT 2.0
    (partial record) or AEDAT4 file is refused here; problems inside the event data are
    reported while streaming.
    """
    path = Path(path)
    if not isinstance(chunk_events, (int, np.integer)) or chunk_events < 1:
        raise ValueError(f"open_events chunk_events must be an integer >= 1, got {chunk_events!r}")
    if expected_sensor_size is not None and not isinstance(expected_sensor_size, SensorSize):
        raise ValueError(f"expected_sensor_size must be a SensorSize or None, got {expected_sensor_size!r}")
    fmt = detect_format(path, max_bytes)
    n_events: int | None = None
    if fmt == "aedat2":
        sensor_size, n_events = DVS128, read_aedat2_header(path).n_events
    elif fmt == "aedat4":
        sensor_size = read_aedat4_sensor_size(path, max_bytes)
    else:
        sensor_size, n_events = read_npz_info(path, max_bytes)
    check_sensor_size(path, sensor_size, expected_sensor_size)
    return EventSource(path, fmt, sensor_size, int(chunk_events), n_events, max_bytes)


def write_events(path: str | os.PathLike, events: np.ndarray, sensor_size: SensorSize) -> Path:
    """Write ``events`` with the writer that the suffix of ``path`` names (``.aedat4``, ``.npz``)."""
    path = Path(path)
    writer = WRITERS.get(path.suffix.lower())
    if writer is None:
        extra = " (AEDAT 2.0 is read-only here)" if path.suffix.lower() in (".aedat", ".dat") else ""
        raise ValueError(f"cannot write {path}: unknown suffix {path.suffix!r}{extra}; use one of {sorted(WRITERS)}")
    return writer(path, events, sensor_size)
