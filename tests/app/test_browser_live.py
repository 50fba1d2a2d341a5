"""The app's live source in a real browser (issue 20 items 4 and 5): `evservo stream` serves the real DVS128
recording on a free port, the page's "Live camera" folder connects to it, the panels update and the rate shows;
a clip is recorded and downloads as AEDAT4; the streamer is killed (the page says it is waiting), started again
(live again, one reconnection); a refused connection is one notification. Judged by what the page and the app
say, with generous timeouts (they only catch a hang). Screenshots: test-artifacts/app_live*.png.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from browser_util import ARTIFACTS, IMAGE_HASH_JS, connected_page, dismiss_webgl_notice, free_port, wait_for
from stream_util import kill_stream, start_stream

from evservo.events import DVS128
from evservo.io import open_events
from evservo_app.gui import panels
from evservo_app.logic.live_source import LiveSnapshot
from evservo_app.main import default_app

pytestmark = pytest.mark.browser

ROOT = Path(__file__).resolve().parents[2]
WAIT_MS = 120_000  # only a hang takes this long (two loaded cores: a spawned child took over 10 s to start)


@pytest.fixture(scope="module")
def app():
    a = default_app(host="127.0.0.1", port=free_port()).start()
    yield a
    a.stop()


@pytest.fixture(scope="module")
def page(browser, app):
    with connected_page(browser, app.url, timeout_ms=WAIT_MS, accept_downloads=True) as pg:
        for folder in ("Stages", "Servo", "Pipeline"):  # make room: the live folder and the status line together
            pg.get_by_text(folder, exact=True).evaluate("e => e.click()")  # a folder title: see test_browser.py
        pg.get_by_text("Live camera", exact=True).evaluate("e => e.click()")  # open the folder
        yield pg


def image_hash(page, label: str):
    img = page.get_by_text(label, exact=True).locator("xpath=following-sibling::div//img")
    return img.evaluate(IMAGE_HASH_JS)


def connect(page, app, address: str) -> None:
    box = page.locator(f'input[value="{app.live.address.value}"]')  # 'Stream (HOST:PORT)' (a mantine id, not ours)
    box.fill(address)
    wait_for(lambda: app.live.address.value == address, 30, "the address to reach the server")
    page.get_by_role("button", name="Connect", exact=True).click()


def test_a_refused_connection_is_one_notification_and_the_simulation_goes_on(page, app):
    port = free_port()  # nothing listens there
    connect(page, app, f"127.0.0.1:{port}")
    note = page.locator(".mantine-Notification-root", has_text="Cannot connect to the live source")
    note.first.wait_for(timeout=WAIT_MS)  # a notification in the tab that asked
    assert f"cannot connect to 127.0.0.1:{port}" in note.first.inner_text()
    page.get_by_text(f"Not connected: cannot connect to 127.0.0.1:{port}").first.wait_for(timeout=WAIT_MS)
    assert not app.runner.replaying  # nothing else changed
    page.get_by_text("Real-time factor").wait_for(timeout=WAIT_MS)
    dismiss_webgl_notice(page)
    page.screenshot(path=str(ARTIFACTS / "app_live_refused.png"))


def test_live_stream_panels_rate_clip_then_waiting_then_live_again(page, app, short_recording, tmp_path):
    port = free_port()
    address = f"127.0.0.1:{port}"
    first = start_stream(short_recording, port, "--loop")
    procs = [first]
    try:
        connect(page, app, address)
        page.get_by_text(f"Live: tcp://{address}").first.wait_for(timeout=WAIT_MS)
        assert app.runner.replaying and isinstance(app.runner.published.snapshot, LiveSnapshot)
        page.get_by_text(" ev/s · lag p50 ").first.wait_for(timeout=WAIT_MS)  # the rate and lag on screen
        page.get_by_text("the arm is not driven (no robot is attached)").first.wait_for(timeout=WAIT_MS)
        page.get_by_text("sensor evservo-stream 128×128 px").first.wait_for(timeout=WAIT_MS)

        # the panels update: the event image and the transitions change while events come
        wait_for(lambda: app.runner.published.snapshot.events_run > 2000, 120, "events through the pipeline")
        shots = [(image_hash(page, panels.LABEL_EVENTS), image_hash(page, panels.LABEL_CLUSTERS))]

        def changed():
            shots.append((image_hash(page, panels.LABEL_EVENTS), image_hash(page, panels.LABEL_CLUSTERS)))
            return shots[-1][0] != shots[0][0] and shots[-1][1] != shots[0][1] and None not in shots[-1]

        wait_for(changed, 120, "the event and transition panels to change")
        rate = app.runner.published.snapshot.rate_eps
        assert rate is not None and rate > 0
        dismiss_webgl_notice(page)
        page.wait_for_timeout(500)
        page.screenshot(path=str(ARTIFACTS / "app_live.png"))

        # record a clip: it downloads as an AEDAT4 file of the events received meanwhile
        page.get_by_role("button", name="Start recording").click()
        page.get_by_text("● recording a clip: ").first.wait_for(timeout=WAIT_MS)
        wait_for(lambda: app.runner.published.snapshot.recorded_events > 1000, 120, "a clip of > 1000 events")
        with page.expect_download(timeout=WAIT_MS) as download:
            page.get_by_role("button", name="Stop and download").click()
        clip = tmp_path / download.value.suggested_filename
        download.value.save_as(clip)
        assert clip.name.startswith("live-") and clip.suffix == ".aedat4"
        source = open_events(clip)
        events = source.read()
        assert source.sensor_size == DVS128 and events.size > 1000
        assert (events["t"][1:] >= events["t"][:-1]).all()
        page.get_by_text("not recording").first.wait_for(timeout=WAIT_MS)

        # the stream stops: the page says it is waiting, and the simulation's controls still answer
        before = app.runner.published.snapshot.connects
        kill_stream(first)
        page.get_by_text(f"Waiting for tcp://{address}").first.wait_for(timeout=WAIT_MS)
        page.get_by_text("the source reconnects with backoff, nothing else stops").first.wait_for(timeout=WAIT_MS)
        page.screenshot(path=str(ARTIFACTS / "app_live_waiting.png"))

        # it starts again: live again, one reconnection more
        procs.append(start_stream(short_recording, port, "--loop"))
        wait_for(lambda: app.runner.published.snapshot.connects == before + 1, 180, "the source to reconnect")
        page.get_by_text(f"Live: tcp://{address}").first.wait_for(timeout=WAIT_MS)
        # connects − 1 of them (the first stream may already have stalled and reconnected under load)
        page.get_by_text(f"reconnections: {before} ·").first.wait_for(timeout=WAIT_MS)
        n = app.runner.published.snapshot.events_run
        wait_for(lambda: app.runner.published.snapshot.events_run > n + 1000, 120, "events after the reconnection")
        # the packet held through the gap is not counted as lag: the lag is the stream's again, far below the gap
        wait_for(lambda: (app.runner.published.snapshot.lag_p99_ms or 1e9) < 2000, 120, "a lag p99 below 2 s")
        page.screenshot(path=str(ARTIFACTS / "app_live_again.png"))

        # disconnect: back to the simulation
        page.get_by_role("button", name="Disconnect").click()
        wait_for(lambda: not app.runner.replaying, 60, "the simulation again")
        page.get_by_text("Real-time factor").wait_for(timeout=WAIT_MS)
    finally:
        for p in procs:
            kill_stream(p)
