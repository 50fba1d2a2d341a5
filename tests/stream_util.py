"""`evservo stream` for the live tests: start it, stop it, or kill it as an unplugged camera would."""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
HANG_S = 120
"""Only a hang waits this long for a streamer to end (s; two loaded cores: a spawned child took over 10 s to start)."""


def start_stream(path: Path, port: int, *extra: str) -> subprocess.Popen:
    """`evservo stream PATH --port PORT EXTRA…` in its own session (so that the whole of it can be killed);
    returns once it listens (its first stdout line), or raises with what it printed."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "evservo.cli", "stream", str(path), "--port", str(port), *extra],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
        start_new_session=True,
    )
    line = proc.stdout.readline()
    if not line.startswith("streaming"):
        proc.kill()
        raise AssertionError(f"evservo stream did not start: {line!r} {proc.stderr.read()!r}")
    return proc


def stop_stream(proc: subprocess.Popen, port: int | None = None) -> None:
    """The streamer asked to end, as DV closing its output does: SIGTERM to its whole session, so that its
    serving child ends now rather than when it next looks for its parent. Given ``port``, returns once the
    port is free again (a new streamer may listen there), within ``HANG_S``."""
    if proc.poll() is None:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGTERM)
    proc.wait(HANG_S)
    if port is not None:
        end = time.monotonic() + HANG_S
        while not port_is_free(port):
            if time.monotonic() > end:
                raise AssertionError(f"port {port} still taken {HANG_S} s after the streamer was stopped")
            time.sleep(0.05)


def port_is_free(port: int) -> bool:
    """Whether a server could listen on 127.0.0.1:``port`` now (with SO_REUSEADDR, as the streamer's own
    socket has, so a closed connection's TIME_WAIT does not count)."""
    with socket.socket() as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True


def kill_stream(proc: subprocess.Popen) -> None:
    """The streamer gone at once, as a camera unplugged: SIGKILL to its whole session (its serving child too)."""
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(HANG_S)
