"""evservo's own event file: a numpy ``.npz`` archive, lossless and quick to load.

Members (each a ``.npy`` array; no pickles, loaded with ``allow_pickle=False``):

- ``events``      1-D array of :data:`evservo.events.EVENT_DTYPE` (t µs, x column, y row, p 1 ON / 0 OFF);
- ``sensor_size`` int64 ``[width, height]`` in pixels;
- ``format``      the string :data:`FORMAT_TAG`;
- ``version``     int, :data:`FORMAT_VERSION` (readers refuse a newer version).

Written compressed (zip deflate) and atomically (see :mod:`evservo.io.atomic`).
"""

from __future__ import annotations

import math
import os
import zipfile
import zlib
from pathlib import Path

import numpy as np

from ..events import EVENT_DTYPE, SensorSize
from .atomic import atomic_write
from .checks import check_file, check_sensor_limits, validate_in_file

FORMAT_TAG = "evservo-events"
FORMAT_VERSION = 1
KEYS = ("events", "sensor_size", "format", "version")
ZIP_MAGIC = b"PK\x03\x04"
MAX_UNPACK_RATIO = 8
"""With ``max_bytes``, the members may unpack to at most this many times ``max_bytes``
(real event data deflates about 3×; a zip bomb, hundreds of times)."""


def write_npz(path: str | os.PathLike, events: np.ndarray, sensor_size: SensorSize) -> Path:
    """Write ``events`` (validated against ``sensor_size``) to ``path``; returns the path.

    The name is kept as given (no ``.npz`` is appended). Atomic: on any error no file
    appears under ``path``.
    """
    path = Path(path)
    if not isinstance(sensor_size, SensorSize):
        raise ValueError(f"write_npz sensor_size must be an evservo.events.SensorSize, got {sensor_size!r}")
    check_sensor_limits(path, sensor_size)  # the readers refuse larger ones
    validate_in_file(events, sensor_size, path)
    with atomic_write(path) as tmp:
        with open(tmp, "wb") as f:
            np.savez_compressed(
                f,
                events=np.ascontiguousarray(events),
                sensor_size=np.array([sensor_size.width, sensor_size.height], dtype=np.int64),
                format=np.array(FORMAT_TAG),
                version=np.array(FORMAT_VERSION, dtype=np.int64),
            )
    return path


def _not_ours(path: Path, problem: str) -> ValueError:
    return ValueError(
        f"{path} is not an evservo events .npz ({problem}); it needs members {KEYS} with "
        f"format={FORMAT_TAG!r}; write one with evservo.io.write_npz(path, events, sensor_size)"
    )


def _npy_header(z: zipfile.ZipFile, info: zipfile.ZipInfo) -> tuple[tuple[int, ...], np.dtype]:
    """Shape and dtype of one ``.npy`` member, from its header only."""
    with z.open(info) as f:
        version = np.lib.format.read_magic(f)
        read_header = np.lib.format.read_array_header_1_0 if version == (1, 0) else np.lib.format.read_array_header_2_0
        shape, _, dtype = read_header(f)
    return shape, dtype


def _check_members(path: Path, max_bytes: int | None) -> tuple[tuple[int, ...], np.dtype]:
    """Before anything is loaded: the keys are there, no member holds pickled objects or declares more data
    than it holds (numpy would allocate what the header declares), and (with ``max_bytes``) the unpacked
    size is within the limit. Returns the shape and dtype of ``events``."""
    try:
        with zipfile.ZipFile(path) as z:
            infos = {info.filename.removesuffix(".npy"): info for info in z.infolist()}
            missing = [k for k in KEYS if k not in infos]
            if missing:
                raise _not_ours(path, f"missing {missing}, found {sorted(infos)}")
            headers = {k: _npy_header(z, infos[k]) for k in KEYS}
    except (zipfile.BadZipFile, zlib.error, OSError, EOFError, KeyError) as err:
        raise ValueError(f"{path} is not a readable .npz (zip) file, truncated or corrupt: {err}") from None
    except ValueError as err:
        if str(err).startswith(str(path)):
            raise
        raise ValueError(f"{path} is a truncated or corrupt .npz: {err}") from None
    for key, (shape, dtype) in headers.items():
        if dtype.hasobject:
            raise _not_ours(path, f"member {key!r} holds Python objects, which are never unpickled")
        declared = math.prod(shape) * dtype.itemsize
        if declared > infos[key].file_size:
            raise ValueError(
                f"{path}: member {key!r} declares shape {shape} ({declared:,} bytes) but holds "
                f"{infos[key].file_size:,}; the file is truncated or corrupt"
            )
    unpacked = sum(info.file_size for info in infos.values())
    if max_bytes is not None and unpacked > MAX_UNPACK_RATIO * max_bytes:
        raise ValueError(
            f"{path} unpacks to {unpacked:,} bytes, more than {MAX_UNPACK_RATIO} × max_bytes="
            f"{int(max_bytes):,}; is it a zip bomb? Otherwise cut the recording shorter or raise the limit"
        )
    return headers["events"]


def read_npz_info(path: str | os.PathLike, max_bytes: int | None = None) -> tuple[SensorSize, int]:
    """``(sensor_size, n_events)`` of an evservo ``.npz``, without loading its events.

    Same checks as :func:`read_npz` apart from those on the event values.
    """
    path = Path(path)
    sensor_size, shape = _read(path, max_bytes, with_events=False)[1:]
    return sensor_size, int(shape[0])


def _check_events_layout(path: Path, shape: tuple[int, ...], dtype: np.dtype) -> None:
    if dtype != EVENT_DTYPE or len(shape) != 1:
        raise ValueError(
            f"{path}: 'events' has dtype {dtype.descr} and shape {shape}, not a 1-D array of "
            f"evservo's EVENT_DTYPE {EVENT_DTYPE.descr}; convert with "
            "evservo.events.make_events(t, x, y, p, sensor_size) and write again"
        )


def read_npz(path: str | os.PathLike, max_bytes: int | None = None) -> tuple[np.ndarray, SensorSize]:
    """Read an evservo ``.npz``: ``(events, sensor_size)``, events validated.

    ``max_bytes`` (optional) bounds the file size, and its unpacked size to
    :data:`MAX_UNPACK_RATIO` × ``max_bytes`` (a guard against zip bombs). Raises ``ValueError`` naming the file for an
    empty, truncated or foreign
    file, a wrong dtype, a newer version, or events outside the stored sensor size.
    """
    return _read(Path(path), max_bytes, with_events=True)[:2]


def _read(path: Path, max_bytes: int | None, with_events: bool):
    check_file(path, max_bytes, what=".npz event file")
    shape, dtype = _check_members(path, max_bytes)
    _check_events_layout(path, shape, dtype)
    try:
        with np.load(path, allow_pickle=False) as archive:
            tag, version, size = archive["format"], archive["version"], archive["sensor_size"]
            events = archive["events"] if with_events else None
    except (ValueError, zipfile.BadZipFile, zlib.error, OSError, EOFError, KeyError) as err:
        raise ValueError(f"{path} is a truncated or corrupt .npz: {type(err).__name__}: {err}") from None
    if tag.shape != () or tag.dtype.kind != "U" or str(tag) != FORMAT_TAG:
        raise _not_ours(path, f"format tag is {tag!r}")
    if version.shape != () or version.dtype.kind not in "iu":
        raise _not_ours(path, f"version is {version!r}")
    if int(version) > FORMAT_VERSION:
        raise ValueError(
            f"{path} is evservo events version {int(version)}, newer than this reader's "
            f"{FORMAT_VERSION}; update evservo"
        )
    if size.shape != (2,) or size.dtype.kind not in "iu":
        raise _not_ours(path, f"sensor_size must be 2 integers [width, height], got {size!r}")
    try:
        sensor_size = SensorSize(int(size[0]), int(size[1]))
    except ValueError as err:
        raise ValueError(f"{path}: stored sensor_size is invalid: {err}") from None
    check_sensor_limits(path, sensor_size)
    if not with_events:
        return None, sensor_size, shape
    _check_events_layout(path, events.shape, events.dtype)
    return validate_in_file(events, sensor_size, path), sensor_size, shape
