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
  ``Terminated`` is printed as unraisable, swallowed, or wrapped in a ``SystemError``; Python's own
  ``KeyboardInterrupt`` for Ctrl-C is lost the same way. So inside the block both signals have a
  handler that also records that they came: :func:`raise_if_stopped` (called by long loops at each
  step) raises the stop again, :func:`terminate_cleanly` raises it on the way out, and
  :func:`stopped_by` finds a wrapped one in an exception's chain.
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


_STOPS = {signal.SIGTERM: Terminated, signal.SIGINT: KeyboardInterrupt}
"""The exception each stopping signal raises inside :func:`terminate_cleanly`."""
_received: list[int] = []
"""The stopping signals that came inside the current :func:`terminate_cleanly` block, in order."""


def _raise_stop(signum, frame) -> None:
    _received.append(signum)
    raise _STOPS[signum](f"stopped by signal {signum}")


def _stop_exception() -> BaseException | None:
    """A new exception for the first stopping signal that came inside the block, or None."""
    if not _received:
        return None
    what = "SIGTERM" if _received[0] == signal.SIGTERM else "Ctrl-C"
    return _STOPS[_received[0]](f"stopped by {what} (raised again: the handler's exception was lost)")


def raise_if_stopped() -> None:
    """Raise :class:`Terminated` (SIGTERM) or ``KeyboardInterrupt`` (Ctrl-C) if that signal came inside
    :func:`terminate_cleanly` and its exception was lost on the way (see the module's docstring).
    Cheap (one list read): call it at each step of a long loop."""
    stop = _stop_exception()
    if stop is not None:
        raise stop


def stop_handled() -> None:
    """Say that the command caught the stop itself and ends as it should (``evservo sweep`` keeps its
    finished runs and returns 130): the block's end then does not raise it again."""
    _received.clear()


def stopped_by(exc: BaseException) -> BaseException | None:
    """The stop behind ``exc``: a :class:`Terminated` or ``KeyboardInterrupt`` in its chain (``__cause__``
    and ``__context__`` followed), or else a new one for a stopping signal that came inside the block;
    None for a fault of its own. A ``SystemError`` of numba's that wraps the handler's exception is a
    stop, not a fault."""
    seen: set[int] = set()
    link: BaseException | None = exc
    while link is not None and id(link) not in seen:
        if isinstance(link, (Terminated, KeyboardInterrupt)):
            return link
        seen.add(id(link))
        link = link.__cause__ or link.__context__
    return _stop_exception()


@contextmanager
def terminate_cleanly() -> Iterator[None]:
    """While inside, SIGTERM raises :class:`Terminated` and Ctrl-C ``KeyboardInterrupt`` in the main thread
    (elsewhere: no change; an ignored Ctrl-C stays ignored). A stop whose exception was lost (see the
    module's docstring) is raised again when the block ends."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    _received.clear()
    previous = {signal.SIGTERM: signal.signal(signal.SIGTERM, _raise_stop)}
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:  # not when started with it ignored
        previous[signal.SIGINT] = signal.signal(signal.SIGINT, _raise_stop)
    try:
        yield
        raise_if_stopped()
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        _received.clear()  # outside a block, no stop is pending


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
