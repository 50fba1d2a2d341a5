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

import errno
import json
import os
import re
import shutil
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
                leftover = directory / name
                if leftover.is_dir() and not leftover.is_symlink():  # a staged output set (output_set)
                    shutil.rmtree(leftover)
                else:
                    leftover.unlink()
                removed.append(leftover)
            except OSError:
                pass
    return removed


def remove_stale_partials_in(directory: str | os.PathLike) -> list[Path]:
    """Remove every temporary file in ``directory`` left by a write whose process no longer runs (after
    SIGKILL: a file whose own name is never written again would keep it for good); returns them."""
    directory = Path(directory)
    try:
        names = os.listdir(directory)
    except OSError:
        return []
    targets = {m["name"] for n in names if (m := _PARTIAL_RE.match(n)) and m["pid"] is not None}
    return [p for name in sorted(targets) for p in remove_stale_partials(directory / name)]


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


def _broken_link(path: Path, what: str, directory: Path) -> ValueError | None:
    """A ``ValueError`` when ``path`` is a symlink that leads nowhere (dangling) or round in a loop, else None."""
    if not os.path.islink(path):
        return None
    try:
        os.stat(path)
    except FileNotFoundError:
        return ValueError(
            f"{what} {directory}: {path} is a symbolic link to {os.readlink(path)!r}, which does not exist "
            "(a dangling link); fix or remove the link, or pick another place"
        )
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            return ValueError(
                f"{what} {directory}: {path} is a symbolic link that loops (too many levels of links); "
                "fix or remove the link, or pick another place"
            )
        return ValueError(f"{what} {directory}: {path} cannot be followed ({exc.strerror}); pick another place")
    return None


def check_writable_dir(
    directory: str | os.PathLike, what: str = "output directory", need_bytes: int = 0, replaceable=None
) -> Path:
    """Refuse, before any work, a ``directory`` that cannot be created and written through; return it resolved.

    Every link on the way is followed (a dangling or looping link, or a path component that is a file, is
    refused); the nearest existing directory must take a new file (a created and removed probe: the only sure
    test of permissions and read-only mounts) and have ``need_bytes`` free. With ``replaceable`` (a function
    of the existing directory's entry names → the names that are not an earlier run's outputs), an existing
    directory is refused unless it is empty or holds only an earlier run's outputs, and the directory beside
    it must take a new file too: :func:`output_set` writes the new set there and swaps it in.
    Raises ``ValueError`` naming the path and the fix.
    """
    directory = Path(directory)
    probe = directory
    while not os.path.lexists(probe) and probe.parent != probe:
        probe = probe.parent
    if (broken := _broken_link(probe, what, directory)) is not None:
        raise broken
    if probe.exists() and not probe.is_dir():
        if probe == directory:
            raise ValueError(
                f"{what} {directory} is a file, not a directory; give a directory (it is created if missing)"
            )
        raise ValueError(f"{what} {directory} cannot be created: {probe} is a file")
    resolved = Path(os.path.realpath(directory))
    _probe_write(Path(os.path.realpath(probe)), f"{what} {directory}")
    if replaceable is not None and resolved.is_dir():
        foreign = sorted(replaceable(os.listdir(resolved), resolved))
        if foreign:
            shown = ", ".join(foreign[:3]) + (" …" if len(foreign) > 3 else "")
            raise ValueError(
                f"{what} {directory} holds {shown}, not the outputs of an earlier run, and a run replaces the "
                "folder's whole contents; give a new or empty directory, or one that holds an earlier run"
            )
        _probe_write(resolved.parent, f"{what} {directory} (the folder beside it, where the new set is staged)")
    if need_bytes > 0:
        free = shutil.disk_usage(os.path.realpath(probe)).free
        if free < need_bytes:
            raise ValueError(
                f"{what} {directory}: the outputs need about {need_bytes / 1e6:.1f} MB and only "
                f"{free / 1e6:.1f} MB are free there; free some space or pick another place"
            )
    return resolved


MANIFEST = ".evservo-outputs.json"
"""The file in every output set that lists its files (written last into the staged set)."""
RENAME_EXCHANGE = 2
"""``renameat2`` flag: swap two paths atomically (Linux >= 3.15)."""


def _exchange(a: Path, b: Path) -> bool:
    """Swap ``a`` and ``b`` in one atomic step where the system allows it; False where it does not."""
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    at_fdcwd = -100
    if renameat2(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), RENAME_EXCHANGE) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.EINVAL, errno.ENOSYS, errno.EPERM, errno.ENOTSUP):  # a file system without the swap
        return False
    raise OSError(err, os.strerror(err), str(a))


def earlier_outputs(known: frozenset[str]):
    """A ``replaceable`` test for :func:`check_writable_dir`: the entries that are not an earlier run's outputs —
    those not listed in its manifest, or (a set written before manifests) not among ``known`` names."""

    def foreign(names: list[str], directory: Path) -> list[str]:
        listed = set(known)
        try:
            listed |= set(json.loads((directory / MANIFEST).read_text())["files"]) | {MANIFEST}
        except (OSError, ValueError, KeyError, TypeError):
            pass
        return [n for n in names if n not in listed or not (directory / n).is_file() or (directory / n).is_symlink()]

    return foreign


@contextmanager
def output_set(out_dir: str | os.PathLike) -> Iterator[Path]:
    """Yield a new staging directory beside ``out_dir``; when the block ends normally, its files (listed in a
    manifest) become ``out_dir``'s whole contents in one atomic swap, and the earlier set is removed.

    A kill at any point leaves ``out_dir`` holding either the earlier set or the new one, never a mix: the
    staging directory (``.NAME.<pid>.<random>.partial``) is removed on any exception and, after SIGKILL, by
    the next run's :func:`remove_stale_partials`. Links in ``out_dir`` are resolved: the set goes where they
    lead. The caller checks first (:func:`check_writable_dir` with ``replaceable``) that ``out_dir`` holds
    nothing but an earlier run's outputs.
    """
    out = Path(os.path.realpath(out_dir))
    out.parent.mkdir(parents=True, exist_ok=True)
    if out.exists() and not out.is_dir():  # became a file since the check: swap nothing with it
        raise NotADirectoryError(errno.ENOTDIR, "it is not a directory (any more)", str(out))
    remove_stale_partials(out)
    stage = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.{os.getpid()}.", suffix=PARTIAL_MARK))
    try:
        yield stage
        names = sorted(os.listdir(stage))
        (stage / MANIFEST).write_text(json.dumps({"files": names}, indent=1) + "\n")
        for name in [*names, MANIFEST]:
            _fsync_path(stage / name)
        os.chmod(stage, 0o777 & ~_umask())
        if not out.exists():
            os.rename(stage, out)
        elif not _exchange(stage, out):
            old = stage.with_name(stage.name.replace(PARTIAL_MARK, "old" + PARTIAL_MARK))
            os.rename(out, old)  # only where the system cannot swap: a kill here leaves both sets whole, hidden
            os.rename(stage, out)
            stage = old
        _fsync_dir(out.parent)
    finally:
        if stage.exists():
            shutil.rmtree(stage, ignore_errors=True)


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
