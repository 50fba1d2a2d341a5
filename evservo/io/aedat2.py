"""Reader of jAER's AEDAT 2.0 files recorded with a DVS128 (128 × 128 pixels).

Layout, as jAER writes it:

- a text header of lines that start with ``#``; the first is ``#!AER-DAT2.0`` and one
  names the chip (``# AEChip: ch.unizh.ini.jaer.chip.retina.DVS128``);
- then records of 8 bytes, big-endian: uint32 address, uint32 timestamp (µs).

DVS128 address bits: bit 0 the polarity (0 = ON, 1 = OFF, so our ``p = 1 - bit``),
bits 1–7 the mirrored column ``xr`` (``x = 127 - xr``), bits 8–14 the row ``y``.
A set bit above 14 is not a DVS128 polarity event and is refused.

Timestamps are 32-bit and wrap in recordings longer than about 71.6 minutes: every
decrease larger than half the 32-bit range adds 2**32 µs to the following events. Times
are returned as the sensor's clock (µs, not shifted to start at zero). Any other
decrease is refused (this reader promises time-sorted output).

:func:`iter_aedat2` streams the file in chunks (never the whole file in memory) and
carries the wrap-around state from chunk to chunk, so any chunk size gives the same events.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

import numpy as np

from ..events import DVS128, EVENT_DTYPE, empty_events, validate_events
from .checks import check_file

MAGIC = b"#!AER-DAT2.0"
RECORD_BYTES = 8
_RECORD_DTYPE = np.dtype([("address", ">u4"), ("timestamp", ">u4")])
_WRAP_US = 1 << 32
_HALF_RANGE_US = 1 << 31
_DVS128_CHIPS = ("DVS128", "eDVS128")
"""Final components of jAER chip class names whose events use the DVS128 address layout."""


@dataclass(frozen=True)
class Aedat2Header:
    """What the header of an AEDAT 2.0 file says.

    ``header_bytes``: size of the text header (offset of the first event record);
    ``chip``: the jAER chip class named by the ``# AEChip:`` line (None when absent);
    ``lines``: the header lines without ``#`` and line ends; ``n_events``: the number
    of 8-byte records after the header.
    """

    path: Path
    header_bytes: int
    chip: str | None
    lines: tuple[str, ...]
    n_events: int


def _read_header_lines(f: BinaryIO) -> tuple[list[bytes], int]:
    """Header lines (raw, line ends kept) and the header size in bytes."""
    lines: list[bytes] = []
    while True:
        first = f.read(1)
        if first != b"#":
            break
        lines.append(first + f.readline())
    return lines, sum(len(line) for line in lines)


def read_aedat2_header(path: str | os.PathLike) -> Aedat2Header:
    """Parse and check the header of a DVS128 AEDAT 2.0 file.

    Raises ``ValueError`` naming the file when it is empty, lacks the ``#!AER-DAT2.0``
    first line, names a chip that is not a DVS128, or has data whose length is not a
    whole number of 8-byte records (a truncated file).
    """
    path = Path(path)
    size = check_file(path, what="AEDAT 2.0 file", allow_empty=True)
    if size == 0:
        raise ValueError(f"AEDAT 2.0 file {path} is empty (0 bytes); expected a '#!AER-DAT2.0' header and events")
    with open(path, "rb") as f:
        lines, header_bytes = _read_header_lines(f)
    if not lines or not lines[0].startswith(MAGIC):
        with open(path, "rb") as f:
            found = f.read(len(MAGIC) + 8)
        raise ValueError(
            f"{path} is not an AEDAT 2.0 file: its first line must be {MAGIC.decode()!r}, found {found!r}; "
            "AEDAT 3.x/4.0 and other formats need another reader"
        )
    text = tuple(line[1:].decode("latin-1").rstrip("\r\n") for line in lines)
    chip = None
    for line in text:
        key, _, value = line.strip().partition(":")
        if key.strip() == "AEChip":
            chip = value.strip()
            break
    if chip is not None and chip.rsplit(".", 1)[-1] not in _DVS128_CHIPS:
        raise ValueError(
            f"{path} was recorded with chip {chip!r}, not a DVS128 (128 × 128); this reader decodes only "
            f"DVS128 addresses (chip class names ending in {_DVS128_CHIPS})"
        )
    data_bytes = size - header_bytes
    trailing = data_bytes % RECORD_BYTES
    if trailing:
        raise ValueError(
            f"{path} is truncated: {data_bytes} bytes of event data after the {header_bytes}-byte header is not a "
            f"multiple of {RECORD_BYTES} ({trailing} trailing bytes); cut the partial record or re-export the file"
        )
    return Aedat2Header(path, header_bytes, chip, text, data_bytes // RECORD_BYTES)


def _decode(records: np.ndarray, path: Path, first_index: int, wraps: int, last_raw: int | None):
    """Records → events; returns (events, wraps, last raw timestamp) for the next chunk."""
    address = records["address"].astype(np.uint32)
    foreign = (address >> 15) != 0
    if np.any(foreign):
        i = int(np.argmax(foreign))  # the first such event (argmax of a bool array), not the largest address
        raise ValueError(
            f"{path}: event {first_index + i} (counting from 0 after the header) has address "
            f"0x{int(address[i]):08x} with bits above 14 set; a DVS128 polarity event uses bits 0-14 only. "
            "Is the file from another chip, or does it hold special events? Export DVS128 polarity events only"
        )
    raw = records["timestamp"].astype(np.int64)
    previous = np.concatenate(([raw[0] if last_raw is None else last_raw], raw[:-1]))
    step = raw - previous
    wrapped = step < -_HALF_RANGE_US
    backwards = (step < 0) & ~wrapped
    if np.any(backwards):
        i = int(np.argmax(backwards))
        raise ValueError(
            f"{path}: timestamps go back by {-int(step[i])} µs at event {first_index + i} (counting from 0 after "
            "the header; a timestamp reset?); this reader needs monotonic time apart from 32-bit wrap-around: "
            "cut the file at the reset (e.g. in jAER) and replay the parts separately"
        )
    wrap_count = wraps + np.cumsum(wrapped, dtype=np.int64)
    events = np.empty(records.shape[0], dtype=EVENT_DTYPE)
    events["t"] = raw + wrap_count * _WRAP_US
    events["x"] = 127 - ((address >> 1) & 0x7F)
    events["y"] = (address >> 8) & 0x7F
    events["p"] = 1 - (address & 1)
    return validate_events(events, DVS128), int(wrap_count[-1]), int(raw[-1])


def iter_aedat2(path: str | os.PathLike, chunk_events: int = 1_000_000) -> Iterator[np.ndarray]:
    """Stream a DVS128 AEDAT 2.0 file as validated :data:`EVENT_DTYPE` chunks.

    Each chunk holds up to ``chunk_events`` events (sensor size DVS128, ``t`` in µs on
    the sensor clock, wrap-around undone). Only one chunk is in memory at a time.
    """
    if not isinstance(chunk_events, (int, np.integer)) or chunk_events < 1:
        raise ValueError(f"iter_aedat2 chunk_events must be an integer >= 1, got {chunk_events!r}")
    header = read_aedat2_header(path)
    wraps, last_raw, done = 0, None, 0
    with open(header.path, "rb") as f:
        f.seek(header.header_bytes)
        while done < header.n_events:
            count = min(int(chunk_events), header.n_events - done)
            records = np.fromfile(f, dtype=_RECORD_DTYPE, count=count)
            if records.shape[0] != count:
                raise ValueError(f"{header.path}: file shrank while reading (got {records.shape[0]} of {count} events)")
            events, wraps, last_raw = _decode(records, header.path, done, wraps, last_raw)
            done += count
            yield events


def read_aedat2(path: str | os.PathLike) -> np.ndarray:
    """Read a whole DVS128 AEDAT 2.0 file into one validated :data:`EVENT_DTYPE` array."""
    chunks = list(iter_aedat2(path))
    return np.concatenate(chunks) if chunks else empty_events()
