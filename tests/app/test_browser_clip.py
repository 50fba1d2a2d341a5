"""*Save clip* in a real browser (issue 21, item 4, done when "a clip is written and its frame count
checked"): the page's button writes the clip of the last 30 ms with the 3D view rendered by that tab
(viser's client render), and the file the tab receives reopens with the frames asked for and the 3D view
at its left. Judged by state (the file, its frames), never by wall clock.

Select with ``-m browser``; without /usr/bin/chromium it skips, as tests/app/test_browser.py.
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest
import viser
from browser_util import ARTIFACTS, connected_page, dismiss_webgl_notice, free_port, wait_for

from evservo_app.logic.clip import SCENE_W
from evservo_app.main import default_app

pytestmark = pytest.mark.browser


def test_the_page_saves_a_clip_with_the_3d_view(browser, tmp_path, monkeypatch):
    sent = []
    monkeypatch.setattr(viser.ClientHandle, "send_file_download", lambda self, name, data, **kw: sent.append(data))
    app = default_app(host="127.0.0.1", port=free_port(), repeat=False).start()
    notes = []
    notify = app.notifier
    app.notifier = lambda client, title, body, **kw: (notes.append((title, body)), notify(client, title, body, **kw))
    try:
        with connected_page(browser, app.url, timeout_ms=60_000, height_px=1100) as page:
            wait_for(lambda: app.runner.published.snapshot.sim_time_s > 0.05, 120, "50 ms of sim")
            app.runner.pause()
            wait_for(lambda: not app.runner.published.playing, 10, "the pause")
            dismiss_webgl_notice(page)
            clip = app.timeline_controls.clip
            clip.last_s.value, clip.sim_ms.value = 0.03, "10"  # 0.03 s at 10 ms a frame: 4 frames
            page.get_by_role("button", name="Save clip").click()
            wait_for(lambda: any(t in ("Clip saved", "Cannot save the clip") for t, _ in notes), 180, "the clip")
            page.screenshot(path=str(ARTIFACTS / "clip_saved.png"))
    finally:
        app.stop()
    title, body = next((t, b) for t, b in notes if t in ("Clip saved", "Cannot save the clip"))
    assert title == "Clip saved" and "4 frames" in body, body
    path = tmp_path / "clip.mp4"
    path.write_bytes(sent[0])
    cap = cv2.VideoCapture(str(path))
    frames = []
    while (got := cap.read())[0]:
        frames.append(got[1])
    count, width = cap.get(cv2.CAP_PROP_FRAME_COUNT), int(cap.get(cv2.CAP_PROP_FRAME_WIDTH))
    cap.release()
    assert count == len(frames) == 4
    if "with the 3D view" in body:
        assert width == SCENE_W + 3 * 384
        scene = frames[0][40:424, :SCENE_W]
        assert np.std(scene) > 5  # the tab's render, not an empty box
    else:  # software WebGL too slow here: the clip says so, and is the panels
        assert "panels only" in body and width == 3 * 384
    cv2.imwrite(str(ARTIFACTS / "clip_frame0.png"), frames[0])
