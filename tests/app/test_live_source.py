"""The app's live source without a browser (issue 20 items 4 and 5): the "Live camera" folder's logic over a real
`evservo stream` on loopback, and its faults.

References: the file streamed (every event arrives, in order, at the file's own sensor size), the app's own
replay of the same file (the same packets give the same pipeline results) and the clip read back. Faults are
judged by the message and by what did not change (no loop swapped in), never by clocks; timeouts only catch a
hang.
"""

from __future__ import annotations

import asyncio
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import viser
from browser_util import free_port
from stream_util import start_stream, stop_stream

from evservo.events import SensorSize, make_events
from evservo.io import open_events, write_events
from evservo_app.gui.live_controls import TITLE_BAD, LiveControls
from evservo_app.logic.images import render_clusters, render_events
from evservo_app.logic.live_source import KINDS, LiveFeed, LiveLoop, LiveSnapshot, live_config, live_status_markdown
from evservo_app.logic.replay_source import ReplayLoop, load_recording
from evservo_app.logic.scenarios import default_settings
from evservo_app.logic.view import DisplayWindow, view_of

ROOT = Path(__file__).resolve().parents[2]
HANG_S = 120  # only a hang takes this long (two loaded cores: a spawned child took over 10 s to start)

FRAMES_ONLY = """
import sys, time
import dv_processing as dv
w = dv.io.NetworkWriter("127.0.0.1", int(sys.argv[1]), dv.io.Stream.FrameStream(0, "frames", "cam", (64, 48)))
print("listening", flush=True)
time.sleep(120)
"""


class FakeRunner:
    """What the folder needs of a SimRunner: ``start_replay``, ``stop_replay``, ``published``."""

    def __init__(self) -> None:
        self.started: list = []
        self.published = type("P", (), {"snapshot": None})()

    def start_replay(self, make, client=None) -> None:
        self.started.append(make)

    def stop_replay(self, client=None) -> None:
        pass


@pytest.fixture
def folder():
    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    notes: list[tuple[str, str]] = []
    runner = FakeRunner()
    controls = LiveControls(server, runner, lambda client, title, body: notes.append((title, body)))
    yield controls, runner, notes
    controls.close()
    server.stop()


def press(controls: LiveControls, coroutine_fn) -> None:
    asyncio.run(coroutine_fn(None))


# ------------------------------------------------------------------ faults
def test_connection_refused_is_one_clear_message_and_changes_nothing(folder):
    controls, runner, notes = folder
    port = free_port()  # nothing listens there
    controls.address.value = f"127.0.0.1:{port}"
    press(controls, controls._on_connect)
    assert runner.started == []  # the simulation stays
    assert len(notes) == 1 and notes[0][0] == TITLE_BAD
    body = notes[0][1]
    assert "\n" not in body and body.startswith(f"cannot connect to 127.0.0.1:{port}") and "evservo stream" in body
    assert "Traceback" not in body and controls.info.content.startswith("Not connected: cannot connect")
    assert not controls.connect.disabled  # it can be tried again


def test_no_camera_found_is_one_clear_message(folder):
    dv = pytest.importorskip("dv_processing")
    if dv.io.camera.discover():
        pytest.skip("a camera is plugged in here")
    controls, runner, notes = folder
    controls.kind.value = KINDS[1]
    press(controls, controls._on_connect)
    assert runner.started == [] and len(notes) == 1
    assert notes[0][1].startswith("no camera found: plug in a DVS128, DAVIS or DVXplorer")


@pytest.mark.parametrize("address", ["localhost", "127.0.0.1:0", "127.0.0.1:http", ""])
def test_a_bad_address_is_refused_before_anything_starts(folder, address):
    controls, runner, notes = folder
    controls.address.value = address
    press(controls, controls._on_connect)
    assert runner.started == [] and len(notes) == 1
    assert "HOST:PORT" in notes[0][1] and repr(address) in notes[0][1]


def test_a_stream_of_frames_only_is_one_clear_message():
    port = free_port()
    proc = subprocess.Popen([sys.executable, "-c", FRAMES_ONLY, str(port)], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "listening"
        with pytest.raises(ValueError, match="sends no event stream") as info:
            LiveFeed.open(live_config(KINDS[0], f"127.0.0.1:{port}"))
    finally:
        proc.kill()
        proc.wait(HANG_S)
    assert "\n" not in str(info.value)


# ------------------------------------------------------------------ a stream at its own size
@pytest.fixture(scope="module")
def davis_file(tmp_path_factory) -> tuple[Path, np.ndarray]:
    """An edge sweeping right over a DAVIS 346 × 260 (numpy events, written by dv-processing as AEDAT4)."""
    size = SensorSize(346, 260)
    rng = np.random.default_rng(11)
    n = 20_000
    t = np.sort(rng.integers(0, 400_000, n))  # 0.4 s
    x = np.clip((t / 400_000 * 300).astype(int) + rng.integers(0, 3, n), 0, 345)
    y = rng.integers(100, 160, n)
    ev = make_events(t, x, y, rng.integers(0, 2, n), size)
    path = write_events(tmp_path_factory.mktemp("davis") / "davis.aedat4", ev, size)
    return path, ev


def test_a_davis346_stream_runs_at_its_size_as_its_replay_does_and_records_a_clip(davis_file, tmp_path):
    path, sent = davis_file
    settings = default_settings("sudden-start")
    port = free_port()
    proc = start_stream(path, port)
    results = []
    try:
        feed = LiveFeed.open(live_config(KINDS[0], f"127.0.0.1:{port}"))
        assert feed.sensor_size == SensorSize(346, 260)
        feed.start_recording()
        loop = LiveLoop(feed, settings)
        end = time.monotonic() + HANG_S
        # every event but those of the last packet, which the cutter holds until the stream goes on
        while loop.snapshot.events_run < sent.size - 2000 and time.monotonic() < end:
            snap = loop.step()
            if snap.pipeline_result is not None and not (results and snap.pipeline_result is results[-1]):
                results.append(snap.pipeline_result)  # a step that waited republishes the last result
        clip = feed.stop_recording()
        snap = loop.snapshot
        loop.close()
    finally:
        stop_stream(proc)
    assert isinstance(snap, LiveSnapshot) and snap.sensor_size == SensorSize(346, 260)
    assert snap.pipeline_config.sensor_size == SensorSize(346, 260)
    text = live_status_markdown(snap, True)
    assert "346×260 px (not the simulated DVS128's 128×128: the pipeline runs at the stream's size)" in text
    assert "the arm is not driven" in text
    view = view_of(snap, tuple(results[-10:]), settings)
    assert view.sensor_shape == (260, 346)
    assert render_events(view).shape == (260, 346, 3) and render_clusters(view).shape == (260, 346, 3)
    received = np.concatenate([r.events for r in results])
    k = received.size
    # every event, in order, with the file's own spacing (the stream stamps t' = start + (t - t0))
    for f in "xyp":
        np.testing.assert_array_equal(received[f], sent[f][:k])
    np.testing.assert_array_equal(received["t"] - received["t"][0], sent["t"][:k] - sent["t"][0])
    assert received["x"].max() > 127  # beyond a DVS128's width
    # the app's replay of the same file: packet for packet the same pipeline figures
    replay = ReplayLoop(load_recording(path, None), settings)
    for live in results:
        r = replay.step().pipeline_result
        assert (len(r.events), len(r.transitions), len(r.clusters)) == (
            len(live.events),
            len(live.transitions),
            len(live.clusters),
        )
        np.testing.assert_array_equal(r.classes, live.classes)
    # the clip: what was received, written as AEDAT4 and read back
    content = LiveControls._write_clip(clip, feed.sensor_size, "clip.aedat4")
    (tmp_path / "clip.aedat4").write_bytes(content)
    back = open_events(tmp_path / "clip.aedat4")
    assert back.sensor_size == SensorSize(346, 260)
    got = back.read()
    assert got.size == clip.size >= k
    np.testing.assert_array_equal(got, clip)
    for f in "xyp":
        np.testing.assert_array_equal(got[f], sent[f][: got.size])


def test_a_republished_result_is_not_counted_twice_in_the_display_window():
    """A live step that waited for a packet publishes the last result again (so the histogram, the clusters and
    the AVF stay on screen); the panels' window must hold it once."""
    from evservo.pipeline import EventPipeline

    size = SensorSize(32, 32)
    pipe = EventPipeline(replace(default_settings("sudden-start").pipeline, sensor_size=size))
    a = pipe.process(make_events([10, 20], [1, 2], [1, 2], [1, 0], size), 1000)
    b = pipe.process(make_events([1010], [3], [3], [1], size), 2000)
    window = DisplayWindow()
    assert window.add(a, 50_000) == (a,)
    assert window.add(a, 50_000) == (a,)  # the same object again: nothing added
    assert window.add(b, 50_000) == (a, b)
    assert window.add(None, 50_000) == (a, b)
