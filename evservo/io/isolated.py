"""Reading an untrusted AEDAT4 file in a child process, with a timeout.

AEDAT4 packets carry no checksum and dv-processing can spin forever on a corrupt one (see
:mod:`evservo.io.aedat4`), so neither the app nor the command line reads AEDAT4 in its own
process. :func:`read_aedat4_isolated` starts a fresh interpreter (``spawn``: no threads or locks
inherited), reads the file there — header included — and writes its events to a temporary ``.npz``
that the caller reads back; after ``timeout_s`` the child is killed and a ``ValueError`` names the
file and the fix. Any error of the child comes back as a ``ValueError`` with its message.
"""

from __future__ import annotations

import multiprocessing
import os
import tempfile
from pathlib import Path

import numpy as np

from ..events import SensorSize
from .npz import read_npz

AEDAT4_TIMEOUT_S = 30.0
"""How long the child may read one AEDAT4 file before it is killed (s). An assumption with a wide
margin: here dv-processing read the 23.5 s real recording written as AEDAT4 (370,039 events,
7.2 bytes each) at 19 million events per second, so a file of the app's 64 MiB limit (about 9
million events) takes about half a second, plus a second or two to start the child; only a hang
takes 30 s. A command-line file of several GB may need more: this is the place to raise it."""
KILL_GRACE_S = 5.0
"""How long to wait for a killed child to be reaped (s)."""


def _convert(src: str, dst: str, sensor: tuple[int, int] | None, max_bytes: int | None) -> None:
    """Child process: read an AEDAT4 file and write its events to ``dst`` (.npz)."""
    from .aedat4 import read_aedat4
    from .npz import write_npz

    size = SensorSize(*sensor) if sensor is not None else None
    events, sensor_size = read_aedat4(src, expected_sensor_size=size, max_bytes=max_bytes)
    write_npz(dst, events, sensor_size)


def _child_main(err_pipe, fn, path: str, args) -> None:
    try:
        fn(*args)
        err_pipe.send(None)
    except Exception as exc:  # a ValueError naming the file, or whatever dv-processing raised
        err_pipe.send(str(exc) if isinstance(exc, ValueError) else f"{path}: cannot read AEDAT4: {exc}")


def _message(pipe) -> str | None:
    """The child's error message; None when it sent none (a crash closes the pipe unsent)."""
    try:
        return pipe.recv() if pipe.poll() else None
    except (EOFError, OSError):
        return None


def call_in_child(fn, args: tuple, path: str | os.PathLike, timeout_s: float) -> None:
    """Run ``fn(*args)`` (a module-level function) in a fresh child process and wait at most ``timeout_s``:
    a ``ValueError`` naming ``path`` when the child is still running then (it is killed), crashed, or raised
    (its message). The machinery of :func:`read_aedat4_isolated`, apart so that a test can make it hang."""
    if not (isinstance(timeout_s, (int, float)) and 0 < timeout_s < float("inf")):
        raise ValueError(f"timeout_s must be a number of seconds > 0, got {timeout_s!r}")
    ctx = multiprocessing.get_context("spawn")
    err_r, err_w = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_child_main, args=(err_w, fn, str(path), args), daemon=True)
    proc.start()
    err_w.close()
    try:
        proc.join(timeout_s)
        if proc.is_alive():
            raise ValueError(
                f"{path}: reading the AEDAT4 file took more than {timeout_s:g} s and was stopped (a corrupt "
                "AEDAT4 file can make dv-processing hang); check the file in iniVation's DV or export it again"
            )
        message = _message(err_r)
    finally:  # also on KeyboardInterrupt: never leave the child behind
        if proc.is_alive():
            proc.kill()
            proc.join(KILL_GRACE_S)
        err_r.close()
    if message:
        raise ValueError(message)
    if proc.exitcode != 0:
        raise ValueError(
            f"{path}: the AEDAT4 reader crashed (exit code {proc.exitcode}); the file is corrupt — "
            "check it in iniVation's DV or export it again"
        )


def read_aedat4_isolated(
    path: str | os.PathLike,
    expected_sensor_size: SensorSize | None = None,
    max_bytes: int | None = None,
    timeout_s: float = AEDAT4_TIMEOUT_S,
) -> tuple[np.ndarray, SensorSize]:
    """Read a whole AEDAT4 file in a child process: ``(events, sensor_size)``; the checks of
    :func:`evservo.io.read_aedat4`, plus a ``ValueError`` when it takes longer than ``timeout_s``."""
    path = Path(path)
    sensor = None if expected_sensor_size is None else (expected_sensor_size.width, expected_sensor_size.height)
    with tempfile.TemporaryDirectory(prefix="evservo-aedat4-") as tmp:
        dst = Path(tmp) / "events.npz"
        call_in_child(_convert, (str(path), str(dst), sensor, max_bytes), path, timeout_s)
        if not dst.is_file():
            raise ValueError(
                f"{path}: the AEDAT4 reader ended without its events; the file is corrupt — "
                "check it in iniVation's DV or export it again"
            )
        return read_npz(dst)
