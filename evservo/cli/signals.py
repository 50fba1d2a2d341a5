"""SIGTERM ends a command the way Ctrl-C does: cleanly, with no half-written file left behind.

Python's default for SIGTERM ends the process at once, skipping every ``finally`` — so a write in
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
