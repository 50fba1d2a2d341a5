"""Where many runs execute: a Dask client on a LocalCluster or on any running Dask scheduler.

:func:`dask_client` is the one way the project gets workers (``evservo sweep``, ``compare`` and
``reproduce`` all use it): ``workers=N`` starts a :class:`distributed.LocalCluster` of N worker
processes with one thread each on 127.0.0.1 (default: one per core this process may use);
``scheduler="tcp://HOST:PORT"`` (or the path of a scheduler JSON file) connects to a running
scheduler, e.g. one started by ``dask scheduler`` / ``dask worker`` or by dask-jobqueue's
``SLURMCluster`` (docs/sweeps.md). Scheduling, retries of a dead worker's tasks, futures and
``as_completed`` are Dask's own; nothing here schedules.

An unreachable scheduler is a ``ValueError`` naming the address, raised before any task is sent;
so is a worker whose evservo version differs from this one (it would compute other results).
"""

from __future__ import annotations

import importlib.util
import logging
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


def _connect(scheduler: str, timeout_s: float):
    from distributed import Client

    target = str(scheduler)
    as_file = target.endswith(".json") and Path(target).is_file()
    if not as_file and not ADDRESS.match(target):
        raise ValueError(
            f"--scheduler {target!r} is not a Dask scheduler address: give tcp://HOST:PORT or a scheduler JSON file"
        )
    try:
        if as_file:
            return Client(scheduler_file=target, timeout=timeout_s)
        return Client(target, timeout=timeout_s)
    except (OSError, TimeoutError) as exc:
        why = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ValueError(
            f"cannot reach the Dask scheduler at {target} within {timeout_s:g} s ({why}); start one "
            "(dask scheduler, docs/sweeps.md) or leave out --scheduler to run on this machine"
        ) from None


@contextmanager
def dask_client(
    workers: int | None = None, scheduler: str | None = None, connect_timeout_s: float = CONNECT_TIMEOUT_S
) -> Iterator:
    """A :class:`distributed.Client`: on a fresh LocalCluster of ``workers`` processes (one thread
    each; None: :func:`local_worker_count`), or connected to ``scheduler``. Closed on exit (a
    LocalCluster with it; a remote cluster is left running). Every worker's evservo version is
    checked (:func:`check_workers`)."""
    if workers is not None and scheduler is not None:
        raise ValueError("give --workers (a cluster on this machine) or --scheduler (a running one), not both")
    if scheduler is not None:
        if isinstance(connect_timeout_s, bool) or not (
            isinstance(connect_timeout_s, (int, float)) and connect_timeout_s > 0
        ):
            raise ValueError(f"the connect timeout must be > 0 (s), got {connect_timeout_s!r}")
        client = _connect(scheduler, float(connect_timeout_s))
        try:
            check_workers(client)
            yield client
        finally:
            client.close()
        return
    n = local_worker_count() if workers is None else workers
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ValueError(f"--workers must be an integer >= 1 (worker processes on this machine), got {n!r}")
    from distributed import Client, LocalCluster

    with (
        LocalCluster(
            n_workers=n,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=":0",  # a free port: never 8787, which another user's cluster may hold
            silence_logs=logging.ERROR,
        ) as cluster,
        Client(cluster) as client,
    ):
        yield client
