"""Atomic file writes: a file appears under its final name only once it is complete.

:func:`atomic_write` hands the writer a temporary path in the destination's own directory (so the
final rename never crosses a file system), named ``.NAME.<pid>.<random>.partial<suffix>``. On a
clean exit it fsyncs the temporary file, gives it the usual permissions (0666 less the umask, as
``open`` would), renames it over the destination and fsyncs the directory. If the writer raises
— any exception, ``KeyboardInterrupt``, or the ``SystemExit`` that the command line turns SIGTERM
into (:mod:`evservo.cli.safety`) — the temporary file is removed and the destination is left as
it was (absent, or the old complete file).

Only a process killed outright (SIGKILL, a power cut) can leave a temporary file behind; then:
the readers refuse any file with such a name (:func:`is_partial_name`), so it is never read as a
recording, and the next write to the same name removes the leftovers of processes that are gone.

:func:`check_writable_dir` and :func:`check_writable_file` say before a long run whether its
outputs can be written, so that a run's results are never lost to a bad ``--out``.
"""

from __future__ import annotations

import os
import re
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

PARTIAL_MARK = ".partial"
"""Part of every temporary name (``.NAME.<pid>.<random>.partial<suffix>``)."""
_PARTIAL_RE = re.compile(r"^\.(?P<name>.+?)\.(?:(?P<pid>\d+)\.)?[A-Za-z0-9_]+\.partial(?:\.[A-Za-z0-9]+)?$")


def is_partial_name(path: str | os.PathLike) -> bool:
    """Whether ``path`` is named like an unfinished temporary file of :func:`atomic_write`."""
    return _PARTIAL_RE.match(Path(path).name) is not None


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's live process
        return True
    return True


def remove_stale_partials(path: str | os.PathLike) -> list[Path]:
    """Remove the temporary files of earlier writes to ``path`` whose process no longer runs; returns them."""
    path = Path(path)
    directory = path.parent if str(path.parent) else Path(".")
    removed = []
    try:
        names = os.listdir(directory)
    except OSError:
        return removed
    for name in names:
        m = _PARTIAL_RE.match(name)
        if m and m["name"] == path.name and m["pid"] is not None and not _alive(int(m["pid"])):
            try:
                (directory / name).unlink()
                removed.append(directory / name)
            except OSError:
                pass
    return removed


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


def check_writable_dir(directory: str | os.PathLike, what: str = "output directory") -> Path:
    """Refuse, before any work, a ``directory`` that is a file or that cannot be created or written.

    A missing directory is fine when its nearest existing parent is a writable directory (it is
    created when the outputs are written). Raises ``ValueError`` naming the path and the fix.
    """
    directory = Path(directory)
    if directory.exists() and not directory.is_dir():
        raise ValueError(f"{what} {directory} is a file, not a directory; give a directory (it is created if missing)")
    probe = directory
    while not probe.exists():
        if probe.parent == probe:
            break
        probe = probe.parent
    if probe.exists() and not probe.is_dir():
        raise ValueError(f"{what} {directory} cannot be created: {probe} is a file")
    _probe_write(probe, f"{what} {directory}")
    return directory


def _probe_write(directory: Path, what: str) -> None:
    """Create and remove a small file in ``directory``: the only sure test (permissions, read-only mounts, root)."""
    try:
        fd, name = tempfile.mkstemp(dir=directory, prefix=".evservo-probe-")
        os.close(fd)
        os.unlink(name)
    except OSError as exc:
        raise ValueError(
            f"{what} cannot be written ({exc.strerror or exc} in {directory}); pick another place"
        ) from None


def check_writable_file(path: str | os.PathLike, what: str = "output file") -> Path:
    """Refuse, before any work, a file ``path`` that is a directory, or whose directory is missing or read-only."""
    path = Path(path)
    directory = path.parent if str(path.parent) else Path(".")
    if path.is_dir():
        raise ValueError(f"{what} {path} is a directory; give a file name")
    if not directory.is_dir():
        raise ValueError(f"{what} {path}: directory {directory} does not exist; create it first")
    _probe_write(directory, f"{what} {path}")
    return path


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
    remove_stale_partials(path)
    prefix = f".{path.name}.{os.getpid()}."
    fd, tmp_name = tempfile.mkstemp(dir=directory, prefix=prefix, suffix=PARTIAL_MARK + suffix)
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
