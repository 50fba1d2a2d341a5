"""A command never loses its results or leaves half a file: outputs checked first, SIGTERM handled.

- :func:`check_outputs` refuses, before the run, an output directory that is a file or cannot be
  created or written, and a recording (``--record``) of an unknown suffix, into a missing or
  read-only directory, or onto a directory or the name of an unfinished temporary file. Each refusal
  is a ``ValueError`` naming the flag, the path and the fix.
- :func:`save_or_fallback` writes a finished run's outputs; when that still fails (the disk filled during
  the run, the folder was removed), it writes them to a new folder under the temporary directory and
  raises :class:`SavedElsewhere`, whose one line names both places (exit code :data:`EXIT_SAVED_ELSEWHERE`).
- Python's default for SIGTERM ends the process at once, skipping every ``finally`` — so a write in
  progress (:func:`evservo.io.atomic_write`) left its temporary file behind. Inside
  :func:`terminate_cleanly`, SIGTERM raises :class:`Terminated` instead (a ``BaseException``, so no
  ``except Exception`` swallows it): every ``finally`` and ``with`` block runs, temporary files are
  removed, child processes are stopped, and the command exits with 143 (128 + SIGTERM, the shell's
  convention).
- An exception raised from a signal handler can be lost: Python runs the handler at whatever bytecode
  the main thread is on, and when that is a ``__del__``, a finalizer, or a Python function that C code
  calls and then clears its error (numba's dispatcher does both when it boxes a kernel's results), the
  ``Terminated`` is printed as unraisable, swallowed, or wrapped in a ``SystemError``. So the handler
  also records that SIGTERM came: :func:`raise_if_terminated` (called by long loops at each step)
  raises it again, :func:`terminate_cleanly` raises it on the way out, and :func:`was_terminated`
  finds a wrapped one in an exception's chain.
"""

from __future__ import annotations

import os
import signal
import tempfile
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from ..io.atomic import check_writable_dir, check_writable_file, is_partial_name

EXIT_TERMINATED = 128 + signal.SIGTERM
"""Exit code after SIGTERM (143)."""
EXIT_INTERRUPTED = 128 + signal.SIGINT
"""Exit code after Ctrl-C (130)."""
EXIT_SAVED_ELSEWHERE = 3
"""Exit code when the outputs could not be written to ``--out`` and went to a fallback folder instead."""
EXIT_SYSTEM = 4
"""Exit code of a fault of the system at the edges (an ``OSError``: no space, read-only, a link or a folder
that went away during the run), reported as one line by :func:`system_fault`."""


def system_fault(command: str, exc: OSError) -> str:
    """The one line for an ``OSError`` that ended ``command``: what failed, on which path, and the fix."""
    what = exc.strerror or (str(exc).splitlines() or [type(exc).__name__])[0]
    where = f": {exc.filename}" if exc.filename else ""
    return (
        f"evservo {command}: error: {what}{where} (a fault of the file system or the machine, not of the input); "
        "free some space, fix the folder's permissions or links, and run again"
    )


class SavedElsewhere(Exception):
    """The outputs are safe, but not where asked: the message names both places and why."""


class Terminated(BaseException):
    """Raised in the main thread when the process receives SIGTERM."""


_sigterm_received = threading.Event()
"""Set by the handler of :func:`terminate_cleanly`, cleared when it is installed."""


def _raise_terminated(signum, frame) -> None:
    _sigterm_received.set()
    raise Terminated(f"terminated by signal {signum}")


def raise_if_terminated() -> None:
    """Raise :class:`Terminated` if SIGTERM came inside :func:`terminate_cleanly` and its exception was lost
    on the way (see the module's docstring). Cheap (one flag read): call it at each step of a long loop."""
    if _sigterm_received.is_set():
        raise Terminated("terminated by SIGTERM (raised again: the handler's exception was lost)")


def was_terminated(exc: BaseException) -> bool:
    """Whether ``exc`` is, or was caused by, a :class:`Terminated` (``__cause__`` and ``__context__``
    followed), or SIGTERM came while it was raised: a ``SystemError`` of numba's that wraps the
    handler's exception is an end by SIGTERM, not a fault."""
    seen: set[int] = set()
    link: BaseException | None = exc
    while link is not None and id(link) not in seen:
        if isinstance(link, Terminated):
            return True
        seen.add(id(link))
        link = link.__cause__ or link.__context__
    return _sigterm_received.is_set()


@contextmanager
def terminate_cleanly() -> Iterator[None]:
    """While inside, SIGTERM raises :class:`Terminated` in the main thread (elsewhere: no change). A SIGTERM
    whose exception was lost (see the module's docstring) raises it again when the block ends."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    _sigterm_received.clear()
    previous = signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        yield
        raise_if_terminated()
    finally:
        signal.signal(signal.SIGTERM, previous)


def check_outputs(out_dir: Path, record: Path | None = None, need_bytes: int = 0, replaceable=None) -> None:
    """Refuse now what would fail only after the run: ``--out DIR`` (links followed, writable, ``need_bytes``
    free, and with ``replaceable`` new, empty or an earlier run's outputs) and ``--record FILE``."""
    check_writable_dir(out_dir, "--out", need_bytes, replaceable)
    if record is None:
        return
    from ..io.open import WRITERS

    if record.suffix.lower() not in WRITERS:
        raise ValueError(f"--record {record}: unknown suffix {record.suffix!r}; use one of {sorted(WRITERS)}")
    if is_partial_name(record):
        raise ValueError(f"--record {record}: that name is reserved for unfinished temporary files; pick another")
    check_writable_file(record, "--record")


def save_or_fallback(write, out_dir: Path) -> list[Path]:
    """``write(out_dir)`` (returns the paths written); if it fails with ``OSError``, ``write`` into a new
    folder under the temporary directory and raise :class:`SavedElsewhere` naming it. If that fails too,
    an ``OSError`` saying both reasons."""
    try:
        return write(out_dir)
    except OSError as exc:
        first = f"{exc.strerror or exc}" + (f" ({exc.filename})" if exc.filename else "")
    try:
        fallback = Path(tempfile.mkdtemp(prefix=f"evservo-unsaved-{os.getpid()}-")) / Path(out_dir).name
        written = write(fallback)
    except OSError as exc:
        raise OSError(
            f"could not write the outputs to {out_dir} ({first}) nor to the temporary directory "
            f"({exc.strerror or exc}); the run's results are lost: free some space and run again"
        ) from None
    raise SavedElsewhere(
        f"could not write the outputs to {out_dir} ({first}); they were saved to {fallback} instead "
        f"({len(written)} files): move them where you want them"
    )
