"""*Save clip* in the app (issue 21, item 4), without a browser: the button's clip downloads to the tab that
clicked with the frames asked for; the 3D view comes from that tab's render, moved to each frame's step; no
render (no tab, a failing one) is a clip of the panels that says so; an error is one notification."""

from __future__ import annotations

import asyncio

import cv2
import numpy as np
import pytest
import viser

from evservo_app.logic.clip import SCENE_W
from evservo_app.logic.timeline import Timeline
from evservo_app.main import default_app

STEPS = 120
"""1 ms steps run before the clips: 0.120 s kept."""


class FakeTab:
    """Stands in for a viser client: renders a flat green image (or fails) and keeps what it downloads."""

    client_id = 7

    def __init__(self, fail: bool = False) -> None:
        self.fail, self.renders, self.files = fail, 0, []

    def get_render(self, height, width, timeout=None):
        self.renders += 1
        if self.fail:
            raise TimeoutError("the tab sent no frame")
        return np.full((height, width, 3), (20, 200, 20), np.uint8)

    def send_file_download(self, name, data):
        self.files.append((name, data))


@pytest.fixture(scope="module")
def app():
    a = default_app(port=0, repeat=False)
    a.notes = []
    a.notifier = lambda client, title, body, **kw: a.notes.append((title, body))
    a.runner.run_steps(STEPS)
    yield a
    a.server.stop()


def click(app, tab) -> None:
    handle = app.timeline_controls.clip.save
    loop = app.server.get_event_loop()
    for cb in list(handle._impl.update_cb):
        out = cb(viser.GuiEvent(client=tab, client_id=7, target=handle))
        if asyncio.iscoroutine(out):
            asyncio.run_coroutine_threadsafe(out, loop).result(120)


def reopen(data: bytes, tmp_path) -> tuple[float, int, tuple[int, int]]:
    path = tmp_path / "got.mp4"
    path.write_bytes(data)
    cap = cv2.VideoCapture(str(path))
    count, n = cap.get(cv2.CAP_PROP_FRAME_COUNT), 0
    size = (int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT)), int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)))
    while cap.read()[0]:
        n += 1
    cap.release()
    return count, n, size


def set_clip(app, last_s: float, sim_ms: str = "10", with_3d: bool = True) -> None:
    clip = app.timeline_controls.clip
    clip.last_s.value, clip.sim_ms.value, clip.with_3d.value = last_s, sim_ms, with_3d


def test_the_clip_downloads_with_the_3d_view_at_every_frame(app, tmp_path):
    set_clip(app, 0.05, "10")  # 0.05 s at 10 ms a frame: 6 frames (both ends in)
    moved = []
    clip = app.timeline_controls.clip
    show = clip.show_step
    clip.show_step = lambda pub: (moved.append(pub.snapshot.sim_time_s), show(pub))
    tab = FakeTab()
    try:
        click(app, tab)
    finally:
        clip.show_step = show
    assert len(tab.files) == 1 and tab.files[0][0].endswith(".mp4")
    count, n, (h, w) = reopen(tab.files[0][1], tmp_path)
    assert count == n == 6 == tab.renders
    assert moved == pytest.approx([0.07, 0.08, 0.09, 0.10, 0.11, 0.12], abs=1e-9)  # the 3D view at each frame's step
    assert w == SCENE_W + 3 * 384
    title, body = app.notes[-1]
    assert title == "Clip saved" and "6 frames" in body and "with the 3D view" in body and f"{w} × {h} px" in body
    assert not app.clip_hold.is_set()  # the GUI thread draws again


def test_without_a_render_the_clip_is_the_panels_and_says_so(app, tmp_path):
    set_clip(app, 0.02, "5")
    tab = FakeTab(fail=True)
    click(app, tab)
    count, n, (h, w) = reopen(tab.files[0][1], tmp_path)
    assert count == n == 5 and w == 3 * 384
    assert "panels only: the 3D view could not be rendered (TimeoutError" in app.notes[-1][1]
    name, data, summary = app.timeline_controls.clip.make(None)  # no tab at all
    assert "panels only: no browser tab to render the 3D view" in summary and data[4:8] == b"ftyp"


def test_an_error_is_one_notification_and_the_app_runs_on(app):
    before, clip = len(app.notes), app.timeline_controls.clip
    kept, clip.timeline = clip.timeline, Timeline()  # as right after a reset: nothing kept
    tab = FakeTab()
    try:
        click(app, tab)
    finally:
        clip.timeline = kept
    assert app.notes[before:] == [
        ("Cannot save the clip", "the timeline is empty: nothing has been stepped since the start or the last reset")
    ]
    assert tab.files == [] and not app.clip_hold.is_set()
    app.runner.run_steps(3)  # the server and the loop run on
    click(app, tab)
    assert app.notes[-1][0] == "Clip saved" and len(tab.files) == 1
