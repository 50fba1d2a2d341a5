"""The live path without hardware: `evservo stream` serves a recording over loopback, `evservo live` and
:class:`evservo.io.live.LiveSource` read it in a child process (issue 20, items 1-3).

References: the recording itself (every event sent arrives, in order, with the recording's own spacing) and
`evservo replay` on the same file (the same figures, packet for packet). Faults are judged by counters
(gaps, connects, failed connects), never by clocks; timeouts only catch a hang.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from stream_util import start_stream, stop_stream

from evservo.cli import main
from evservo.events import DVS128, SensorSize, make_events
from evservo.io import open_events, read_npz, write_events
from evservo.io.live import LiveConfig, LiveSource

ROOT = Path(__file__).resolve().parents[2]
RECORDING = ROOT.parent / "shared" / "data" / "dvs128" / "DVS128-2017-03-21-short.aedat"
if not RECORDING.is_file():
    RECORDING = Path("/work/shared/data/dvs128/DVS128-2017-03-21-short.aedat")
PEN = ["--tau1", "5000", "--tau2", "60000"]  # the hand-moved pen's band (tests/runs/test_replay.py)
HANG_S = 60  # only a hang takes this long


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def cut(tmp_path_factory) -> Path:
    """1.5 s of the real DVS128 recording, its busiest (1.5 s to 3.0 s: 60,845 events), as .npz."""
    events = open_events(RECORDING).read()
    rel = events["t"] - events["t"][0]
    part = events[(rel >= 1_500_000) & (rel < 3_000_000)]
    path = tmp_path_factory.mktemp("live") / "cut.npz"
    write_events(path, part, DVS128)
    return path


def _windows_without_clock(summary: dict) -> list[dict]:
    """Per-window figures that do not carry the sensor clock's origin (a stream stamps on the wall clock)."""
    keys = ("events_read", "events_kept", "transitions", "clusters_max", "band_cluster_max_members", "avf_packets")
    return [{k: w[k] for k in keys} | {"avf_centre": (w["avf"] or {}).get("centre_px")} for w in summary["windows"]]


def _stream_live_and_replay(path: Path, tmp_path: Path, *flags: str) -> tuple[dict, dict, np.ndarray]:
    port = _free_port()
    proc = start_stream(path, port)
    try:
        rec = tmp_path / "rec.npz"
        code = main(["live", "--stream", f"127.0.0.1:{port}", "--duration", str(HANG_S), "--reconnects", "0",
                     "--quiet-s", "4", "--record", str(rec), "--out", str(tmp_path / "live"), "--no-plots",
                     "--no-progress", *flags])  # fmt: skip
        assert code == 0
        sent = proc.communicate(timeout=HANG_S)[0]
    finally:
        stop_stream(proc)
    assert code == 0 and proc.returncode == 0, sent
    assert main(["replay", str(path), "--out", str(tmp_path / "replay"), "--no-plots", "--no-progress", *flags]) == 0
    live = json.loads((tmp_path / "live" / "summary.json").read_text())
    replayed = json.loads((tmp_path / "replay" / "summary.json").read_text())
    return live, replayed, read_npz(rec)[0]


def test_every_event_streamed_arrives_in_order_and_live_figures_equal_replay(cut, tmp_path):
    live, replayed, received = _stream_live_and_replay(cut, tmp_path, *PEN)
    sent = read_npz(cut)[0]
    # every event, in order: the stream stamps t' = start + (t - t0) at speed 1, so the spacing is the file's
    assert received.size == sent.size == live["live"]["events"]
    np.testing.assert_array_equal(received["t"] - received["t"][0], sent["t"] - sent["t"][0])
    for f in "xyp":
        np.testing.assert_array_equal(received[f], sent[f])
    counts = live["live"]
    # each connection ended in one gap, and the source ended on the one refused retry --reconnects 0 allows
    assert counts["gaps"] == counts["connects"] >= 1 and counts["failed_connects"] == 1
    assert live["source"]["sensor_size"] == [128, 128]
    # packets are cut on the first event's time in both, so each 1 ms packet holds the same events:
    # totals, per-window counts, cluster maxima, AVF packets and centres, the Δt histogram are all equal
    for key in ("events_read", "events_kept", "transitions", "n_windows", "windows_with_band_clusters",
                "windows_with_avf", "dt_histogram"):  # fmt: skip
        assert live[key] == replayed[key], key
    assert _windows_without_clock(live) == _windows_without_clock(replayed)
    assert live["windows_with_avf"] > 0  # the pen is found: the comparison is not between two empty runs


def test_a_davis346_stream_runs_at_its_own_size(tmp_path):
    """Events made with numpy, written by dv-processing as a DAVIS 346 × 260 AEDAT4: an edge sweeping right."""
    size = SensorSize(346, 260)
    rng = np.random.default_rng(7)
    n = 20_000
    t = np.sort(rng.integers(0, 400_000, n))  # 0.4 s
    x = np.clip((t / 400_000 * 300).astype(int) + rng.integers(0, 3, n), 0, 345)
    y = rng.integers(100, 160, n)
    path = write_events(tmp_path / "davis.aedat4", make_events(t, x, y, rng.integers(0, 2, n), size), size)
    live, replayed, received = _stream_live_and_replay(path, tmp_path)
    assert live["source"]["sensor_size"] == [346, 260] == replayed["source"]["sensor_size"]
    assert received.size == n and received["x"].max() > 127  # beyond a DVS128's width
    assert _windows_without_clock(live) == _windows_without_clock(replayed)


def test_connection_refused_is_one_clear_line(capsys):
    port = _free_port()  # nothing listens there
    assert main(["live", "--stream", f"127.0.0.1:{port}", "--duration", "5", "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and err.startswith("evservo live: error: cannot connect to 127.0.0.1:") and str(port) in err


def test_no_camera_is_one_clear_line(capsys):
    dv = pytest.importorskip("dv_processing")
    if dv.io.camera.discover():
        pytest.skip("a camera is plugged in here")
    assert main(["live", "--camera", "--duration", "5", "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and err.startswith("evservo live: error: no camera found")


@pytest.mark.parametrize("address", ["localhost", "127.0.0.1:0", "127.0.0.1:http", ":7777"])
def test_a_bad_stream_address_is_one_clear_line(address, capsys):
    assert main(["live", "--stream", address, "--duration", "1", "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "--stream must be HOST:PORT" in err and repr(address) in err


def test_a_stream_that_stops_is_waited_for_then_reconnected(cut):
    """The stream is stopped after 5,000 events: the source reports waiting (a gap), and when a new stream
    listens on the same port it reconnects and events flow again, in order. (A loaded machine can stall the
    first stream for longer than the quiet time before it is stopped: a "waiting" then must not start the
    second streamer while the first still holds the port, so only a wait after the stop does.)"""
    port = _free_port()
    first = start_stream(cut, port, "--loop")
    procs = [first]
    statuses = []
    stopped = {}  # once the first streamer is stopped: the source's connects and the statuses seen by then

    def on_status(status, detail):
        statuses.append(status)
        if status == "waiting" and stopped and len(procs) == 1:
            procs.append(start_stream(cut, port, "--loop"))

    cfg = LiveConfig(stream=("127.0.0.1", port), quiet_s=1.0, backoff_s=0.2, backoff_max_s=1.0, max_reconnects=20)
    received, after = [], 0
    try:
        with LiveSource(cfg, on_status) as source:
            assert source.connect() == DVS128
            for ev in source.chunks(HANG_S):
                received.append(ev)
                if stopped:
                    after += ev.size
                elif source.counters.events >= 5000:
                    stop_stream(first, port)  # and its port free again, for the next streamer
                    stopped.update(connects=source.counters.connects, statuses=len(statuses))
                if stopped and source.counters.connects > stopped["connects"] and after >= 5000:
                    break
    finally:
        for p in procs:
            stop_stream(p)
    c = source.counters
    assert len(procs) == 2 and c.connects > stopped["connects"] and c.gaps >= 1, c
    since = statuses[stopped["statuses"] :]
    assert "waiting" in since and "live" in since[since.index("waiting") :], statuses  # live again after waiting
    t = np.concatenate(received)["t"]
    assert np.all(np.diff(t) >= 0) and c.dropped_backwards == 0
    assert statuses[-1] == "ended"


def test_lag_quantiles_bracket_known_lags():
    """Analytic: 99 events 5 ms late and 1 event 2 s late; p50 is 5 ms, p99 still 5 ms, p100 2 s (bin edges
    are 1/20 decade apart, so each quantile is its lag rounded up by less than 12.3 %)."""
    from evservo.io.live import LiveCounters

    c = LiveCounters()
    assert c.lag_quantile_us(0.5) is None
    lags = np.array([5_000] * 99 + [2_000_000])
    c.add_lags(lags, lags // 2)
    for q, lag in ((0.5, 5_000), (0.99, 5_000), (1.0, 2_000_000)):
        assert lag <= c.lag_quantile_us(q) < lag * 10**0.05
    assert 2_500 <= c.lag_quantile_us(0.5, arrival=True) < 2_500 * 10**0.05


FRAMES_ONLY = """
import sys, time
import dv_processing as dv
w = dv.io.NetworkWriter("127.0.0.1", int(sys.argv[1]), dv.io.Stream.FrameStream(0, "frames", "cam", (64, 48)))
print("listening", flush=True)
time.sleep(60)
"""


def test_a_stream_without_events_is_one_clear_line(capsys):
    """A DV output of frames only: the live command says so and exits with 2 (no traceback, no hang)."""
    port = _free_port()
    proc = subprocess.Popen([sys.executable, "-c", FRAMES_ONLY, str(port)], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "listening"
        assert main(["live", "--stream", f"127.0.0.1:{port}", "--duration", "5", "--no-progress"]) == 2
    finally:
        proc.kill()
        proc.wait(HANG_S)
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "sends no event stream" in err


def test_a_stop_lost_inside_a_chunk_ends_evservo_live_at_the_next_chunk(cut, tmp_path, monkeypatch, capsys):
    """A SIGTERM whose exception is lost (as in a kernel's call: tests/cli/test_sigterm_lost.py) while the
    first chunk is handled ends the command with 143 at the next one, with nothing written."""
    from evservo.cli.safety import Terminated
    from evservo.io.live import LiveSource

    real_chunks, taken = LiveSource.chunks, []

    def chunks(self, duration_s):
        for ev in real_chunks(self, duration_s):
            if not taken:
                try:  # the handler's exception, lost
                    os.kill(os.getpid(), signal.SIGTERM)
                    time.sleep(5)
                except Terminated:
                    pass
            taken.append(ev.size)
            yield ev

    monkeypatch.setattr(LiveSource, "chunks", chunks)
    port = _free_port()
    proc = start_stream(cut, port)
    try:
        code = main(["live", "--stream", f"127.0.0.1:{port}", "--duration", str(HANG_S), "--reconnects", "0",
                     "--out", str(tmp_path / "live"), "--no-plots", "--no-progress"])  # fmt: skip
    finally:
        stop_stream(proc)
    assert code == 143 and len(taken) == 1, (code, taken)
    assert "evservo live: terminated (SIGTERM); no output was left half-written" in capsys.readouterr().err
    assert not (tmp_path / "live").exists()
