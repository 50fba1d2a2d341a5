"""``evservo app``: check where it will listen, say what that exposes, serve until Ctrl-C or SIGTERM.

- The port: a port in use is an error naming it (viser alone would silently take the next free
  one, so two apps could run unnoticed on 8080 and 8081); ``--port 0`` asks for any free port, and
  the URL printed says which.
- The address: 127.0.0.1 by default. Anything else (``0.0.0.0`` in a container) is reachable from
  the network, and the app has no login: a warning says what anyone who reaches it can then do.
- The data folder (:mod:`evservo_app.logic.data_folder`): the only place server-path replay reads from.
- The URL: printed once, when the page shows the simulation's first step (viser's own banner, printed as
  its server is built and before the app is set up, is kept quiet: :func:`evservo_app.main._quiet_server`).
"""

from __future__ import annotations

import errno
import ipaddress
import logging
import signal
import socket
import sys
import threading
import time
from pathlib import Path

from evservo.cli.safety import raise_if_stopped, stop_handled

from .logic.data_folder import DataFolder, default_data_dir
from .logic.replay_source import UPLOAD_LIMIT_BYTES

log = logging.getLogger("evservo.app")

AUTO = "auto"
"""``--data-dir auto``: the project's shared recordings when present, else off."""


def is_loopback(host: str) -> bool:
    """Whether ``host`` is reachable from this machine only (127.0.0.0/8, ::1, ``localhost``)."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def check_port(host: str, port: int) -> None:
    """Refuse a port that is out of range or that another program holds (``port 0``: any free one), and an
    address this machine cannot listen on (viser would try a thousand ports on it, then wait forever)."""
    if isinstance(port, bool) or not isinstance(port, int) or not 0 <= port <= 65535:
        raise ValueError(f"--port must be an integer in 0..65535 (0: any free port), got {port!r}")
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as the server itself binds
        try:
            s.bind((host, port))
        except OSError as exc:
            if exc.errno == errno.EADDRINUSE:
                raise ValueError(
                    f"--port {port} on {host} is in use by another program (another evservo app?); stop it, "
                    "pick another port with --port N, or use --port 0 for any free port"
                ) from None
            raise ValueError(
                f"cannot listen on {host}:{port}: {exc.strerror or exc}; check --host and --port"
            ) from None


def network_warning(host: str, port: int, data: DataFolder, upload_limit_bytes: int = UPLOAD_LIMIT_BYTES) -> str | None:
    """What a network user can do with an app listening on ``host`` (None for a loopback address)."""
    if is_loopback(host):
        return None
    where = f"replay any recording in {data.root}" if data.enabled else "replay no server files (no --data-dir)"
    return (
        f"WARNING: evservo app listens on {host}:{port}, beyond this machine, and has no login. Anyone who "
        f"can reach that address can watch the simulation, change every setting, reset and drive the arm, "
        f"upload recordings of up to {upload_limit_bytes / 2**20:g} MiB each, and {where}. "
        "Use --host 127.0.0.1 (the default) unless that is what you want."
    )


class _QuietHandshakes(logging.Filter):
    """A client that connects and sends no valid HTTP (a port scan, a health probe) is a warning line,
    not an ERROR with a traceback: the server log's tracebacks stay for the server's own faults."""

    def filter(self, record: logging.LogRecord) -> bool:
        if str(record.msg).startswith("opening handshake failed"):
            reason = record.exc_info[1] if record.exc_info else None
            record.msg, record.args = f"a client's opening handshake failed: {reason!r}", ()
            record.exc_info, record.exc_text = None, None
            record.levelno, record.levelname = logging.WARNING, "WARNING"
        return True


def resolve_data_dir(value: str | None) -> DataFolder:
    """``--data-dir``: ``auto`` (default), ``off``, or a folder."""
    if value in (None, AUTO):
        return DataFolder.at(default_data_dir())
    if value == "off":
        return DataFolder()
    return DataFolder.at(Path(value))


def serve(host: str = "127.0.0.1", port: int = 8080, scenario: str | None = None, data_dir: str | None = AUTO) -> int:
    """Serve the app on ``host:port``, print its URL (and any warning), run until Ctrl-C or SIGTERM.

    Returns the exit code; bad ``--host``, ``--port`` or ``--data-dir`` raise ``ValueError``."""
    data = resolve_data_dir(data_dir)  # bad flags fail before the slow imports
    check_port(host, port)
    from .main import default_app  # pulls in viser and the loop

    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    logging.getLogger("websockets.server").addFilter(_QuietHandshakes())
    app = default_app(host=host, port=port, scenario=scenario, data=data)
    bound = app.server.get_port()
    if port and bound != port:  # another program took it between the check and the bind
        app.stop()
        raise ValueError(f"--port {port} on {host} was taken while the app started; try again or use --port 0")
    stop = threading.Event()
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, lambda *_: stop.set())
    app.start()
    warning = network_warning(host, bound, data)
    if warning:
        print(warning, file=sys.stderr, flush=True)
        log.warning(warning)
    folder = f"; server files from {data.root}" if data.enabled else "; server-path replay off (no --data-dir)"
    try:
        while not stop.is_set() and not app.wait_ready(0.2):
            raise_if_stopped()  # the page says "warming up" meanwhile; the URL is printed once it shows the sim
        if not stop.is_set():
            print(f"evservo app running at {app.url}  (Ctrl-C to stop){folder}", flush=True)
        while not stop.is_set():
            time.sleep(0.2)
            raise_if_stopped()  # a Ctrl-C whose exception a callback's C code lost
    except KeyboardInterrupt:
        stop_handled()  # Ctrl-C is how the app is meant to stop: exit code 0
    finally:
        app.stop()
    return 0
