"""The sweep engine's edges: the local cluster listens on loopback only, a scheduler that never answers is
refused within the connect timeout, and bad timeouts, scheduler files and dashboard addresses are one clear
error each."""

from __future__ import annotations

import ipaddress
import socket
import threading
import time

import psutil
import pytest

from evservo.cli import main
from evservo.runs.engine import dask_client

pytestmark = pytest.mark.timeout(300)


def listening_addresses() -> list[tuple[int, str, int]]:
    """(pid, ip, port) of every listening socket of this process and its children."""
    me = psutil.Process()
    found = []
    for proc in [me, *me.children(recursive=True)]:
        try:
            conns = proc.net_connections(kind="inet")
        except psutil.Error:  # a child that just ended
            continue
        found += [(proc.pid, c.laddr.ip, c.laddr.port) for c in conns if c.status == psutil.CONN_LISTEN]
    return found


def test_a_local_cluster_and_its_dashboard_listen_on_loopback_only():
    before = set(listening_addresses())
    with dask_client(workers=1) as client:
        opened = [a for a in listening_addresses() if a not in before]
        link = client.dashboard_link
    assert len(opened) >= 3, opened  # the scheduler, its dashboard, the worker
    assert [a for a in opened if not ipaddress.ip_address(a[1]).is_loopback] == []
    assert link.startswith("http://127.0.0.1:")


@pytest.fixture
def mute_scheduler():
    """A TCP server that accepts every connection and never sends a byte."""
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen()
    accepted = []

    def accept():
        while True:
            try:
                accepted.append(server.accept()[0])
            except OSError:
                return

    threading.Thread(target=accept, daemon=True).start()
    yield f"tcp://127.0.0.1:{server.getsockname()[1]}", accepted
    server.close()
    for conn in accepted:
        conn.close()


def test_a_scheduler_that_accepts_and_never_answers_is_refused_within_the_timeout(mute_scheduler):
    address, accepted = mute_scheduler
    start = time.monotonic()
    with pytest.raises(ValueError, match=rf"cannot reach the Dask scheduler at {address} within 1 s"):
        with dask_client(scheduler=address, connect_timeout_s=1.0):
            pass
    assert accepted  # it did connect: the silence, not a refused port, is what timed out
    assert time.monotonic() - start < 60  # Dask's Client alone waited forever here


@pytest.mark.parametrize(
    "timeout, message",
    [
        ("inf", r"--connect-timeout must be finite, got inf: a scheduler that never answers would hang"),
        ("nan", r"--connect-timeout must be a number of seconds > 0, got nan"),
        ("0", r"--connect-timeout must be a number of seconds > 0, got 0.0"),
        ("-1", r"--connect-timeout must be a number of seconds > 0, got -1.0"),
    ],
)
def test_the_connect_timeout_must_be_finite_and_positive(tmp_path, capsys, timeout, message):
    code = main(["sweep", str(tmp_path / "g.toml"), "--scheduler", "tcp://127.0.0.1:1", "--connect-timeout", timeout])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert __import__("re").search(message, err), err


@pytest.mark.parametrize(
    "content, why",
    [
        (b"\x00\xffgarbage", "is not a Dask scheduler file"),
        (b"[]", r"is not a Dask scheduler file \(no scheduler address in it"),
        (b"{}", r"is not a Dask scheduler file \(no scheduler address in it"),
        (b'{"address": 5}', r"is not a Dask scheduler file \(no scheduler address in it"),
        (b'{"address": "not an address"}', r"is not a Dask scheduler file \(no scheduler address in it"),
        (b"", r"is not a Dask scheduler file \(Expecting value"),
    ],
    ids=["garbage", "empty list", "empty object", "number", "not an address", "empty file"],
)
def test_a_bad_scheduler_file_is_one_clear_line(tmp_path, capsys, content, why):
    path = tmp_path / "scheduler.json"
    path.write_bytes(content)
    with pytest.raises(ValueError, match=rf"--scheduler .*scheduler.json {why}"):
        with dask_client(scheduler=str(path), connect_timeout_s=1.0):
            pass


@pytest.mark.parametrize("address", ["nonsense", "127.0.0.1:99999", "127.0.0.1"])
def test_a_bad_dashboard_address_is_refused_before_any_run(tmp_path, capsys, address):
    code = main(["sweep", str(tmp_path / "g.toml"), "--workers", "1", "--dashboard-address", address])
    err = capsys.readouterr().err.strip()
    assert code == 2 and err.startswith(f"evservo sweep: error: --dashboard-address {address!r} is not HOST:PORT")
    assert list(tmp_path.iterdir()) == []
