"""Atomic file writes: a file appears under its final name only once it is complete.

:func:`atomic_write` hands the writer a temporary path in the destination's own
directory (so the final rename never crosses a file system). On a clean exit it fsyncs
the temporary file, gives it the usual permissions (0666 less the umask, as ``open``
would), renames it over the destination and fsyncs the directory. If the writer raises,
the temporary file is removed and the destination is left as it was (absent, or the old
complete file). A crash of the whole process can leave a hidden ``.NAME.*.partial*``
file behind, never a truncated file under the final name.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

PARTIAL_MARK = ".partial"
"""Part of every temporary name (``.NAME.<random>.partial<suffix>``)."""


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _fsync_path(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _fsync_dir(directory: Path) -> None:
    """Best effort: make the rename durable (not every file system allows it)."""
    try:
        _fsync_path(directory)
    except OSError:
        pass


@contextmanager
def atomic_write(path: str | os.PathLike, suffix: str = "") -> Iterator[Path]:
    """Yield a temporary path to write; on success it becomes ``path`` atomically.

    ``suffix`` ends the temporary name, for writers that insist on an extension
    (dv-processing's AEDAT4 writer aborts the process on any other than ``.aedat4``).
    The writer must have closed its file before the ``with`` block ends.
    Raises ``ValueError`` when the destination's directory does not exist or ``path``
    is a directory.
    """
    path = Path(path)
    directory = path.parent if str(path.parent) else Path(".")
    if not directory.is_dir():
        raise ValueError(f"cannot write {path}: directory {directory} does not exist; create it first")
    if path.is_dir():
        raise ValueError(f"cannot write {path}: it is a directory; give a file name")
    fd, tmp_name = tempfile.mkstemp(dir=directory, prefix=f".{path.name}.", suffix=PARTIAL_MARK + suffix)
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        yield tmp
        _fsync_path(tmp)
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    _fsync_dir(directory)
