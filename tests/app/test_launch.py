"""``evservo app``: a busy port is an error (0: any free port), a network address is a warning that
says what it exposes, a bad --data-dir is a clear error, the URL is printed once (when the page shows the
simulation; viser's own banner stays quiet), and SIGTERM stops it cleanly."""

from __future__ import annotations

import signal
import socket
import subprocess
import sys
import time

import pytest

from evservo_app.launch import check_port, is_loopback, network_warning, resolve_data_dir
from evservo_app.logic.data_folder import DataFolder

pytestmark = pytest.mark.timeout(180)
EVSERVO = [sys.executable, "-c", "import sys; from evservo_app.cli import main; sys.exit(main())"]


@pytest.fixture
def busy_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        yield s.getsockname()[1]


def test_a_busy_port_is_an_error_naming_it_and_the_way_out(busy_port):
    with pytest.raises(ValueError, match=rf"--port {busy_port} on 127.0.0.1 is in use .* --port 0 for any free port"):
        check_port("127.0.0.1", busy_port)
    check_port("127.0.0.1", 0)  # any free port: nothing to check
    with pytest.raises(ValueError, match=r"--port must be an integer in 0\.\.65535"):
        check_port("127.0.0.1", 70000)
    for port in (8080, 0):  # with --port 0 too: viser would try a thousand ports there, then wait forever
        with pytest.raises(ValueError, match=rf"cannot listen on 192\.0\.2\.1:{port}: .*check --host"):
            check_port("192.0.2.1", port)  # TEST-NET-1: not an address of this machine


def test_only_loopback_addresses_count_as_private():
    assert all(is_loopback(h) for h in ("127.0.0.1", "127.1.2.3", "::1", "localhost"))
    assert not any(is_loopback(h) for h in ("0.0.0.0", "::", "192.168.1.5", "myhost"))


def test_a_network_address_warns_what_anyone_can_then_do(tmp_path):
    assert network_warning("127.0.0.1", 8080, DataFolder.at(tmp_path)) is None
    text = network_warning("0.0.0.0", 8080, DataFolder.at(tmp_path))
    for words in ("0.0.0.0:8080", "no login", "change every setting", "upload recordings of up to 64 MiB",
                  f"replay any recording in {tmp_path.resolve()}", "--host 127.0.0.1"):  # fmt: skip
        assert words in text, words
    assert "replay no server files" in network_warning("::", 8080, DataFolder())


def test_data_dir_choices(tmp_path):
    assert resolve_data_dir("off") == DataFolder()
    assert resolve_data_dir(str(tmp_path)).root == tmp_path.resolve()
    with pytest.raises(ValueError, match="is not an existing folder"):
        resolve_data_dir(str(tmp_path / "nope"))


def test_the_command_refuses_a_busy_port_and_a_bad_data_dir(busy_port, tmp_path):
    for argv, message in (
        (["--port", str(busy_port)], f"--port {busy_port} on 127.0.0.1 is in use"),
        (["--port", "0", "--data-dir", str(tmp_path / "nope")], "is not an existing folder"),
    ):
        proc = subprocess.run([*EVSERVO, "app", *argv], capture_output=True, text=True, timeout=120)
        assert proc.returncode == 2 and proc.stderr.startswith("evservo app: error: "), proc.stderr
        assert message in proc.stderr and len(proc.stderr.splitlines()) == 1 and "Traceback" not in proc.stderr


@pytest.mark.slow
def test_on_a_network_address_it_warns_prints_its_port_and_stops_on_sigterm(tmp_path):
    proc = subprocess.Popen(
        [*EVSERVO, "app", "--host", "0.0.0.0", "--port", "0", "--data-dir", "off"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=tmp_path,
    )
    try:
        before = []
        line = proc.stdout.readline()
        while line and not line.startswith("evservo app"):
            before.append(line)
            line = proc.stdout.readline()
        assert not any("http://" in b or "ws://" in b for b in before), before  # viser's own banner stays quiet
        assert line.startswith("evservo app running at http://127.0.0.1:") and "server-path replay off" in line
        port = int(line.split("127.0.0.1:")[1].split()[0])
        assert port != 0
        with socket.create_connection(("127.0.0.1", port), timeout=10):
            pass  # it listens there
        time.sleep(0.5)
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(60) == 0
        assert "http://" not in proc.stdout.read()  # the URL is printed once
        err = proc.stderr.read()
        assert "WARNING: evservo app listens on 0.0.0.0:" in err and "no login" in err
        assert "Traceback" not in err
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(10)


def test_the_printed_url_opens_for_ipv4_ipv6_and_wildcard_hosts():
    from urllib.parse import urlsplit

    from evservo_app.main import page_url

    for host, want_host in [("127.0.0.1", "127.0.0.1"), ("0.0.0.0", "127.0.0.1"), ("::1", "::1"), ("::", "::1")]:
        url = urlsplit(page_url(host, 8080))  # parsed as a browser would: host and port apart
        assert (url.scheme, url.hostname, url.port) == ("http", want_host, 8080), page_url(host, 8080)
    assert page_url("::1", 8080) == "http://[::1]:8080"
