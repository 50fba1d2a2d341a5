"""A command never loses its results or leaves half a file: outputs checked first, SIGTERM handled.

- :func:`check_outputs` refuses, before the run, an output directory that is a file or cannot be
  created or written, and a recording (``--record``) of an unknown suffix, into a missing or
  read-only directory, or onto a directory or the name of an unfinished temporary file. Each refusal
  is a ``ValueError`` naming the flag, the path and the fix.
- Python's default for SIGTERM ends the process at once, skipping every ``finally`` — so a write in
  progress (:func:`evservo.io.atomic_write`) left its temporary file behind. Inside
  :func:`terminate_cleanly`, SIGTERM raises :class:`Terminated` instead (a ``BaseException``, so no
  ``except Exception`` swallows it): every ``finally`` and ``with`` block runs, temporary files are
  removed, child processes are stopped, and the command exits with 143 (128 + SIGTERM, the shell's
  convention).
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from ..io.atomic import check_writable_dir, check_writable_file, is_partial_name

EXIT_TERMINATED = 128 + signal.SIGTERM
"""Exit code after SIGTERM (143)."""
EXIT_INTERRUPTED = 128 + signal.SIGINT
"""Exit code after Ctrl-C (130)."""


class Terminated(BaseException):
    """Raised in the main thread when the process receives SIGTERM."""


def _raise_terminated(signum, frame) -> None:
    raise Terminated(f"terminated by signal {signum}")


@contextmanager
def terminate_cleanly() -> Iterator[None]:
    """While inside, SIGTERM raises :class:`Terminated` in the main thread (elsewhere: no change)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def check_outputs(out_dir: Path, record: Path | None = None) -> None:
    """Refuse now what would fail only after the run: ``--out DIR`` and ``--record FILE``."""
    check_writable_dir(out_dir, "--out")
    if record is None:
        return
    from ..io.open import WRITERS

    if record.suffix.lower() not in WRITERS:
        raise ValueError(f"--record {record}: unknown suffix {record.suffix!r}; use one of {sorted(WRITERS)}")
    if is_partial_name(record):
        raise ValueError(f"--record {record}: that name is reserved for unfinished temporary files; pick another")
    check_writable_file(record, "--record")
