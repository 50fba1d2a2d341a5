"""Where many runs execute: a Dask client on a LocalCluster or on any running Dask scheduler.

:func:`dask_client` is the one way the project gets workers (``evservo sweep``, ``compare`` and
``reproduce`` all use it): ``workers=N`` starts a :class:`distributed.LocalCluster` of N worker
processes with one thread each on 127.0.0.1 (default: one per core this process may use);
``scheduler="tcp://HOST:PORT"`` (or the path of a scheduler JSON file) connects to a running
scheduler, e.g. one started by ``dask scheduler`` / ``dask worker`` or by dask-jobqueue's
``SLURMCluster`` (docs/sweeps.md). Scheduling, retries of a dead worker's tasks, futures and
``as_completed`` are Dask's own; nothing here schedules.

An unreachable scheduler is a ``ValueError`` naming the address, raised before any task is sent:
also one that accepts the connection and never answers (Dask's ``Client`` would wait for it forever,
whatever its timeout; :func:`_probe` asks it for its identity within the timeout first), and a
scheduler file that is not one. So is a worker whose evservo version differs from this one (it would
compute other results). The LocalCluster and its dashboard listen on 127.0.0.1 only, unless
``dashboard_address`` asks for another address.
"""

from __future__ import annotations

import asyncio
import importlib.util
import json
import logging
import math
import os
import re
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from .fingerprint import package_version

CONNECT_TIMEOUT_S = 10.0
"""How long to wait for a scheduler to answer (s) before saying it cannot be reached."""
ADDRESS = re.compile(r"^(tcp|tls|ucx|inproc|ws|wss)://\S+$|^[\w.\-\[\]:]+:\d+$")
"""What a scheduler address looks like: ``tcp://host:port`` (or another Dask protocol), or ``host:port``."""
DASHBOARD_ADDRESS = "127.0.0.1:0"
"""Where the LocalCluster's dashboard listens: loopback, on a free port (never 8787, which another user's
cluster may hold). ``:PORT`` or ``0.0.0.0:PORT`` serves it on every interface: worker lists, logs and
call stacks to anyone who can reach the machine."""
HOST_PORT = re.compile(r"^(?P<host>[\w.\-]*|\[[0-9A-Fa-f:.]+\]):(?P<port>\d{1,5})$")


def local_worker_count() -> int:
    """Cores this process may run on (its CPU affinity where the OS tells it, else the core count)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # macOS, Windows
        return os.cpu_count() or 1


def _has_bokeh() -> bool:
    return importlib.util.find_spec("bokeh") is not None


def dashboard_link(client) -> str | None:
    """The Dask dashboard's URL when the scheduler serves one, else None: its HTTP server is always
    there, the dashboard pages only where bokeh is installed beside the scheduler."""
    try:
        if "dashboard" not in client.scheduler_info().get("services", {}) or not client.run_on_scheduler(_has_bokeh):
            return None
        return client.dashboard_link
    except Exception:  # noqa: BLE001 (a dashboard is a convenience; its absence is not an error)
        return None


def check_workers(client) -> dict[str, str]:
    """Every connected worker's evservo version (address → version); ``ValueError`` when one
    differs from this process's or cannot import evservo. No worker yet (a cluster still scaling
    up) is fine: tasks wait for workers."""
    mine = package_version()
    try:
        versions = client.run(package_version)
    except Exception as exc:  # noqa: BLE001 (what a worker raised, whatever it was)
        why = f"{type(exc).__name__}: {exc}".splitlines()[0]
        raise ValueError(f"a Dask worker cannot import evservo ({why}); install it on the workers") from None
    wrong = {a: v for a, v in versions.items() if v != mine}
    if wrong:
        addr, v = next(iter(wrong.items()))
        raise ValueError(f"Dask worker {addr} has evservo {v}, this process {mine}; install the same version there")
    return versions


def check_timeout(timeout_s, what: str = "--connect-timeout") -> float:
    """A finite number of seconds > 0, or a ``ValueError`` saying so (an infinite wait hangs on a mute scheduler)."""
    if isinstance(timeout_s, bool) or not isinstance(timeout_s, (int, float)) or not timeout_s > 0:
        raise ValueError(f"{what} must be a number of seconds > 0, got {timeout_s!r}")
    if not math.isfinite(timeout_s):
        raise ValueError(
            f"{what} must be finite, got {timeout_s!r}: a scheduler that never answers would hang the command; "
            "give the seconds to wait, e.g. 10"
        )
    return float(timeout_s)


def check_dashboard_address(address: str) -> str:
    """``HOST:PORT`` (``HOST`` may be empty: every interface; ``PORT`` 0: a free one), or a ``ValueError``."""
    m = HOST_PORT.match(str(address))
    if m is None or int(m["port"]) > 65535:
        raise ValueError(
            f"--dashboard-address {address!r} is not HOST:PORT; give e.g. 127.0.0.1:0 (loopback, a free port, the "
            "default) or 0.0.0.0:8787 (every interface: anyone who reaches this machine sees the dashboard)"
        )
    return str(address)


def read_scheduler_file(path: Path) -> str:
    """The scheduler address in a Dask scheduler file (``dask scheduler --scheduler-file``), or a ``ValueError``."""
    try:
        info = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        why = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ValueError(
            f"--scheduler {path} is not a Dask scheduler file ({why}); give the JSON file that "
            "`dask scheduler --scheduler-file FILE` writes, or tcp://HOST:PORT"
        ) from None
    address = info.get("address") if isinstance(info, dict) else None
    if not isinstance(address, str) or not ADDRESS.match(address):
        raise ValueError(
            f"--scheduler {path} is not a Dask scheduler file (no scheduler address in it: a JSON object with "
            'an "address" such as "tcp://HOST:PORT"); give the file `dask scheduler --scheduler-file FILE` '
            "writes, or tcp://HOST:PORT"
        )
    return address


async def _identity(address: str, timeout_s: float) -> dict:
    from distributed.comm import connect

    comm = await connect(address, timeout=timeout_s)
    try:
        await comm.write({"op": "identity", "reply": True})
        return await comm.read()
    finally:
        comm.abort()


def _probe(address: str, timeout_s: float) -> None:
    """Ask the scheduler at ``address`` for its identity, all of it within ``timeout_s``; ``ValueError`` when it
    cannot be reached, does not answer in time, or answers as something other than a Dask scheduler."""
    try:
        reply = asyncio.run(asyncio.wait_for(_identity(address, timeout_s), timeout_s))
    except (OSError, TimeoutError, asyncio.TimeoutError) as exc:
        why = str(exc).splitlines()[0] if str(exc) else "no answer"
        raise ValueError(
            f"cannot reach the Dask scheduler at {address} within {timeout_s:g} s ({why}); start one "
            "(dask scheduler, docs/sweeps.md) or leave out --scheduler to run on this machine"
        ) from None
    except Exception as exc:  # noqa: BLE001 (whatever the far end sent that is not Dask's protocol)
        reply = exc
    if not isinstance(reply, dict) or reply.get("type") != "Scheduler":
        raise ValueError(f"{address} answered, but not as a Dask scheduler; give the address `dask scheduler` prints")


def scheduler_address(scheduler: str) -> str:
    """The address ``--scheduler`` names (itself, or the one in its scheduler JSON file), without connecting;
    a ``ValueError`` when it is neither."""
    target = str(scheduler)
    if target.endswith(".json") and Path(target).is_file():
        return read_scheduler_file(Path(target))
    if not ADDRESS.match(target):
        raise ValueError(
            f"--scheduler {target!r} is not a Dask scheduler address: give tcp://HOST:PORT or a scheduler JSON file"
        )
    return target


def _connect(scheduler: str, timeout_s: float):
    from distributed import Client

    target = str(scheduler)
    address = scheduler_address(target)
    if "://" not in address or address.startswith("tcp://"):  # TLS and the others need the security settings
        _probe(address, timeout_s)
    try:
        return Client(address, timeout=timeout_s)
    except (OSError, TimeoutError) as exc:
        why = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ValueError(
            f"cannot reach the Dask scheduler at {target} within {timeout_s:g} s ({why}); start one "
            "(dask scheduler, docs/sweeps.md) or leave out --scheduler to run on this machine"
        ) from None


@contextmanager
def dask_client(
    workers: int | None = None,
    scheduler: str | None = None,
    connect_timeout_s: float = CONNECT_TIMEOUT_S,
    dashboard_address: str = DASHBOARD_ADDRESS,
) -> Iterator:
    """A :class:`distributed.Client`: on a fresh LocalCluster of ``workers`` processes (one thread
    each; None: :func:`local_worker_count`) on 127.0.0.1 with its dashboard at ``dashboard_address``,
    or connected to ``scheduler`` (which must answer within ``connect_timeout_s``, finite). Closed on
    exit (a LocalCluster with it; a remote cluster is left running). Every worker's evservo version is
    checked (:func:`check_workers`)."""
    if workers is not None and scheduler is not None:
        raise ValueError("give --workers (a cluster on this machine) or --scheduler (a running one), not both")
    if scheduler is not None:
        client = _connect(scheduler, check_timeout(connect_timeout_s))
        try:
            check_workers(client)
            yield client
        finally:
            client.close()
        return
    n = local_worker_count() if workers is None else workers
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ValueError(f"--workers must be an integer >= 1 (worker processes on this machine), got {n!r}")
    check_dashboard_address(dashboard_address)
    from distributed import Client, LocalCluster

    with (
        LocalCluster(
            n_workers=n,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=dashboard_address,  # loopback unless asked (":0" served every interface)
            silence_logs=logging.ERROR,
        ) as cluster,
        Client(cluster) as client,
    ):
        yield client
