"""AEDAT 4.0 (iniVation DV) event files, read and written through dv-processing.

dv-processing is an optional dependency, imported only when an AEDAT4 file is used
(``pip install dv-processing``, or the project's test extra ``pip install -e '.[test]'``).

Conversion between our events and ``dv.EventStore``: ``t`` ↔ timestamp (µs, int64),
``x``/``y`` ↔ x/y (dv keeps them as int16, so both sizes must be at most 32767),
``p`` 1 (ON) ↔ polarity True (ON). dv's stores accept only non-negative, non-decreasing
timestamps. The file holds one event stream named ``events`` of one camera; its
resolution is the sensor size.

Quirks of dv-processing 2.0.4 that this module works around or reports:

- its reader and writer refuse any file name not ending in ``.aedat4`` (the writer by
  aborting the whole process), so writes go to a temporary ``….aedat4`` name and reads of
  differently named files go through a symlink (or copy) called ``….aedat4``;
- a truncated file raises ``RuntimeError`` in dv; here it is a ``ValueError`` naming the file
  (except a cut of at most the last 4 bytes, the LZ4 end mark of the file's data table,
  which dv does not notice; all events are intact then);
- AEDAT4 packets carry no checksum: a flipped byte inside compressed data can go unnoticed
  or make dv's reader spin forever. Read untrusted files in a separate process with a
  timeout.
- dv reads the packets through the file's data table and does not check the packet headers
  against it; a data table position that points into a packet's body made dv-processing 2.1.1
  spin forever. So before dv sees a file, :func:`read_aedat4_layout` walks its structure (the
  header's size, the ``IOHeader`` flatbuffer's data table position, every packet header) and
  refuses any size or offset that points past the file or off a packet boundary.

The layout (the format's specification, as dv-processing 2.1.1 writes it with every compression):
``#!AER-DAT4.0\r\n``, an int32 header size, the ``IOHeader`` flatbuffer (compression, int64
data table position, -1 when there is none, the XML info), then packets, each an int32 stream id,
an int32 byte size and that many bytes, back to back, and the (compressed) data table from its
position to the end of the file.
"""

from __future__ import annotations

import os
import shutil
import struct
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..events import EVENT_DTYPE, SensorSize, empty_events
from .atomic import atomic_write
from .checks import check_file, check_sensor_limits, check_sensor_size, validate_in_file

MAGIC = b"#!AER-DAT4.0"
DV_SUFFIX = ".aedat4"
CAMERA_NAME = "evservo"
"""Camera name written into files (dv needs one)."""
WRITE_CHUNK_EVENTS = 1_000_000
"""Events converted to one ``dv.EventStore`` at a time while writing."""


def import_dv():
    """Import dv-processing, or raise ``ImportError`` that says how to install it."""
    try:
        import dv_processing
    except ImportError as err:
        raise ImportError(
            "AEDAT4 files need the optional dependency dv-processing: "
            "pip install dv-processing  (or, in this project: pip install -e '.[test]')"
        ) from err
    return dv_processing


def _dv_message(err: Exception) -> str:
    """The one informative line of a dv-processing C++ exception (skips source paths, stack)."""
    for line in str(err).splitlines():
        text = line.strip()
        if text and not text.startswith("/") and not text.startswith("Stacktrace") and not text[0].isdigit():
            head, _, info = text.partition("Error info:")
            return head.strip(" -:") or info.strip()
    return str(err).splitlines()[0] if str(err) else type(err).__name__


def _check_for_dv(events: np.ndarray, sensor_size: SensorSize, path: Path) -> None:
    if events.size and int(events["t"][0]) < 0:
        raise ValueError(
            f"cannot write {path}: AEDAT4 (dv-processing) needs timestamps >= 0 µs, the first is "
            f"{int(events['t'][0])} µs; shift the times, e.g. events['t'] -= events['t'][0]"
        )


def to_event_store(events: np.ndarray):
    """Our events (sorted, t >= 0) → a new ``dv.EventStore`` (polarity True = ON)."""
    dv = import_dv()
    store = dv.EventStore()
    push = store.push_back
    for t, x, y, p in zip(events["t"].tolist(), events["x"].tolist(), events["y"].tolist(), (events["p"] > 0).tolist()):
        push(t, x, y, p)
    return store


def from_dv_numpy(batch: np.ndarray) -> np.ndarray:
    """A ``dv.EventStore.numpy()`` array (timestamp, x, y, polarity) → our :data:`EVENT_DTYPE`.

    Not validated here: coordinates are checked against the sensor size by the caller.
    """
    out = np.empty(batch.shape[0], dtype=EVENT_DTYPE)
    out["t"] = batch["timestamp"]
    x, y = batch["x"], batch["y"]
    if batch.size and (x.min() < 0 or y.min() < 0):
        raise ValueError(
            f"AEDAT4 batch has negative coordinates (x min {x.min()}, y min {y.min()}); "
            "the file is corrupt: export it again from its source"
        )
    out["x"] = x
    out["y"] = y
    out["p"] = batch["polarity"] != 0
    return out


def write_aedat4(path: str | os.PathLike, events: np.ndarray, sensor_size: SensorSize) -> Path:
    """Write ``events`` (validated against ``sensor_size``) to an AEDAT4 file at ``path``.

    One event-only camera stream of resolution ``sensor_size``, LZ4 compressed. Atomic:
    nothing appears under ``path`` unless the whole file was written. Returns the path.
    """
    path = Path(path)
    if not isinstance(sensor_size, SensorSize):
        raise ValueError(f"write_aedat4 sensor_size must be an evservo.events.SensorSize, got {sensor_size!r}")
    check_sensor_limits(path, sensor_size)  # the readers refuse larger ones
    validate_in_file(events, sensor_size, path)
    _check_for_dv(events, sensor_size, path)
    dv = import_dv()
    config = dv.io.MonoCameraWriter.EventOnlyConfig(CAMERA_NAME, (sensor_size.width, sensor_size.height))
    with atomic_write(path, suffix=DV_SUFFIX) as tmp:
        _write_with_dv(dv, tmp, config, events)
    return path


def _write_with_dv(dv, tmp: Path, config, events: np.ndarray) -> None:
    """Write and close (dv finishes the file when the writer is destroyed)."""
    writer = dv.io.MonoCameraWriter(str(tmp), config)
    try:
        for start in range(0, max(events.size, 1), WRITE_CHUNK_EVENTS):
            writer.writeEvents(to_event_store(events[start : start + WRITE_CHUNK_EVENTS]))
    finally:
        del writer


@contextmanager
def _dv_readable_path(path: Path) -> Iterator[Path]:
    """``path`` itself when it ends in ``.aedat4``, else a temporary ``….aedat4`` link to it."""
    if path.suffix == DV_SUFFIX:
        yield path
        return
    with tempfile.TemporaryDirectory(prefix="evservo-aedat4-") as tmp_dir:
        alias = Path(tmp_dir) / ("recording" + DV_SUFFIX)
        try:
            alias.symlink_to(path.resolve())
        except OSError:
            shutil.copyfile(path, alias)
        yield alias


HEADER_START = len(MAGIC) + 2
"""Where the int32 header size lies: after the magic and its ``\\r\\n`` (bytes)."""
COMPRESSIONS = range(5)
"""The ``IOHeader`` compression codes: none, LZ4, LZ4 high, Zstd, Zstd high."""


@dataclass(frozen=True)
class Aedat4Layout:
    """Where the parts of an AEDAT4 file lie (byte offsets into the file)."""

    file_bytes: int
    header_bytes: int
    """The ``IOHeader`` flatbuffer's size, the int32 at :data:`HEADER_START`."""
    compression: int
    table_position: int
    """The data table's offset, -1 when the file has none (its writer did not close it)."""
    table_position_at: int
    """Where the int64 data table position itself lies in the file."""
    packets: tuple[tuple[int, int, int], ...]
    """``(offset, stream id, size)`` of every packet header, in file order."""

    @property
    def data_start(self) -> int:
        return HEADER_START + 4 + self.header_bytes


def _corrupt(path: Path, detail: str) -> ValueError:
    return ValueError(
        f"{path} is not a readable AEDAT4 file (truncated or corrupt): {detail}; "
        "export it again from its source (iniVation's DV) or copy it again whole"
    )


def read_aedat4_layout(path: str | os.PathLike) -> Aedat4Layout:
    """Walk the structure of the AEDAT4 file at ``path`` (no events decoded) and return its layout;
    ``ValueError`` naming the file and the field when a size or offset points past the file or off a
    packet boundary, or a field is out of its range."""
    path = Path(path)
    size = path.stat().st_size
    with open(path, "rb") as f:
        head = f.read(HEADER_START + 4)
        if head[: len(MAGIC)] != MAGIC:
            raise ValueError(f"{path} is not an AEDAT4 file: it must start with {MAGIC.decode()!r}, found {head!r}")
        if len(head) < HEADER_START + 4:
            raise _corrupt(path, f"the file ends ({size} bytes) before its header size")
        (header_bytes,) = struct.unpack_from("<i", head, HEADER_START)
        start = HEADER_START + 4
        if not 0 < header_bytes <= size - start:
            raise _corrupt(
                path, f"the header size {header_bytes} at byte {HEADER_START} is not within the file ({size} bytes)"
            )
        header = f.read(header_bytes)
        compression, table_position, table_at = _io_header(path, header, start)
        end = table_position if table_position >= 0 else size
        if table_position >= 0 and not start + header_bytes <= table_position < size:
            raise _corrupt(
                path,
                f"the data table position {table_position} (at byte {table_at}) is not between the end of the "
                f"header ({start + header_bytes}) and the end of the file ({size})",
            )
        packets, pos = [], start + header_bytes
        limit = "its data table" if end < size else "the end of the file"
        while pos < end:
            f.seek(pos)
            raw = f.read(8)
            if len(raw) < 8 or pos + 8 > end:
                raise _corrupt(
                    path,
                    f"the packet header at byte {pos} runs past {limit} at byte {end}",
                )
            stream, nbytes = struct.unpack("<ii", raw)
            if stream < 0 or nbytes < 1 or pos + 8 + nbytes > end:
                raise _corrupt(
                    path,
                    f"the packet at byte {pos} declares stream {stream} and {nbytes} bytes, which do not fit before "
                    f"{limit} at byte {end}",
                )
            packets.append((pos, stream, nbytes))
            pos += 8 + nbytes
    return Aedat4Layout(size, header_bytes, compression, table_position, table_at, tuple(packets))


def _io_header(path: Path, buf: bytes, start: int) -> tuple[int, int, int]:
    """``(compression, data table position, where that position lies in the file)`` of the ``IOHeader``
    flatbuffer ``buf`` (which begins at byte ``start`` of the file); every offset bounds-checked."""

    def read(fmt: str, at: int, what: str):
        if not 0 <= at <= len(buf) - struct.calcsize(fmt):
            raise _corrupt(path, f"the header's {what} offset {at} is outside the header ({len(buf)} bytes)")
        return struct.unpack_from(fmt, buf, at)[0]

    root = read("<I", 0, "root table")
    vtable = root - read("<i", root, "root table")
    vtable_bytes = read("<H", vtable, "field table")
    fields = [read("<H", vtable + 4 + 2 * i, "field table") for i in range(max(0, (vtable_bytes - 4) // 2))]
    compression = read("<i", root + fields[0], "compression") if fields and fields[0] else 0
    if compression not in COMPRESSIONS:
        raise _corrupt(path, f"the header's compression code {compression} is not one of {list(COMPRESSIONS)}")
    if len(fields) < 2 or not fields[1]:
        return compression, -1, -1
    return compression, read("<q", root + fields[1], "data table position"), start + root + fields[1]


def _open_recording(dv, path: Path, real_path: Path):
    try:
        recording = dv.io.MonoCameraRecording(str(path))
    except RuntimeError as err:
        raise ValueError(
            f"{real_path} is not a readable AEDAT4 file (truncated or corrupt): {_dv_message(err)}"
        ) from None
    resolution = recording.getEventResolution()
    if not recording.isEventStreamAvailable() or resolution is None:
        raise ValueError(f"{real_path} holds no event stream (streams: {recording.getStreamNames()})")
    width, height = resolution
    try:
        size = SensorSize(int(width), int(height))
    except ValueError as err:
        raise ValueError(f"{real_path}: event stream resolution is invalid: {err}") from None
    return recording, check_sensor_limits(real_path, size)


def read_aedat4_sensor_size(path: str | os.PathLike, max_bytes: int | None = None) -> SensorSize:
    """The event stream's resolution as a :class:`SensorSize`, without reading events."""
    path = Path(path)
    check_file(path, max_bytes, what="AEDAT4 file")
    read_aedat4_layout(path)
    dv = import_dv()
    with _dv_readable_path(path) as dv_path:
        return _open_recording(dv, dv_path, path)[1]


def iter_aedat4(
    path: str | os.PathLike,
    chunk_events: int | None = None,
    expected_sensor_size: SensorSize | None = None,
    max_bytes: int | None = None,
) -> Iterator[np.ndarray]:
    """Stream the events of an AEDAT4 file as validated :data:`EVENT_DTYPE` arrays.

    With ``chunk_events=None`` each array is one batch as stored in the file; with an
    integer, arrays of exactly that many events (the last may be shorter). Checks happen
    when iteration starts: ``ValueError`` naming the file for an empty, truncated or
    foreign file, one over ``max_bytes``, or one whose sensor size is not
    ``expected_sensor_size`` (when given).
    """
    if chunk_events is not None and (not isinstance(chunk_events, (int, np.integer)) or chunk_events < 1):
        raise ValueError(f"iter_aedat4 chunk_events must be an integer >= 1 or None, got {chunk_events!r}")
    path = Path(path)
    check_file(path, max_bytes, what="AEDAT4 file")
    read_aedat4_layout(path)
    dv = import_dv()
    with _dv_readable_path(path) as dv_path:
        recording, sensor_size = _open_recording(dv, dv_path, path)
        check_sensor_size(path, sensor_size, expected_sensor_size)
        batches = _batches(recording, sensor_size, path)
        yield from (batches if chunk_events is None else _rechunk(batches, int(chunk_events)))


def _batches(recording, sensor_size: SensorSize, path: Path) -> Iterator[np.ndarray]:
    last_t, done = None, 0
    while True:
        try:
            store = recording.getNextEventBatch()
        except RuntimeError as err:
            raise ValueError(f"{path}: cannot read an event batch (truncated or corrupt): {_dv_message(err)}") from None
        if store is None:
            return
        if store.size() == 0:
            continue
        try:
            events = from_dv_numpy(store.numpy())
        except ValueError as err:
            raise ValueError(f"{path}: {err}") from None
        validate_in_file(events, sensor_size, path, last_t, done)
        last_t, done = int(events["t"][-1]), done + events.size
        yield events


def _rechunk(batches: Iterator[np.ndarray], chunk_events: int) -> Iterator[np.ndarray]:
    """Regroup arrays into arrays of ``chunk_events`` events (the last may be shorter)."""
    pending: list[np.ndarray] = []
    held = 0
    for batch in batches:
        pending.append(batch)
        held += batch.size
        if held >= chunk_events:
            joined = np.concatenate(pending)
            cut = (held // chunk_events) * chunk_events
            yield from np.split(joined[:cut], cut // chunk_events)
            pending, held = [joined[cut:]], held - cut
    if held:
        yield np.concatenate(pending)


def read_aedat4(
    path: str | os.PathLike, expected_sensor_size: SensorSize | None = None, max_bytes: int | None = None
) -> tuple[np.ndarray, SensorSize]:
    """Read a whole AEDAT4 file: ``(events, sensor_size)``; same checks as :func:`iter_aedat4`."""
    path = Path(path)
    sensor_size = read_aedat4_sensor_size(path, max_bytes)
    check_sensor_size(path, sensor_size, expected_sensor_size)
    chunks = list(iter_aedat4(path, max_bytes=max_bytes))
    return (np.concatenate(chunks) if chunks else empty_events()), sensor_size
