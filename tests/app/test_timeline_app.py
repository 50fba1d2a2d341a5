"""The Timeline folder of the app without a browser: the page's cursor moves reach every panel and the
status line (time to 0.1 ms), a bad value is a notification naming the range, the step buttons step a
paused simulation at the live edge, and a recording's seek and playback speed name their ranges."""

from __future__ import annotations

import asyncio
from types import SimpleNamespace

import numpy as np
import pytest
import viser

from evservo.events import DVS128
from evservo.io import write_events
from evservo_app.main import default_app

pytestmark = pytest.mark.slow

PAGE = SimpleNamespace(client_id=1)
"""Stands in for the tab that sent a value (the app ignores updates without a client: its own writes)."""


def from_page(app, handle, value=None) -> None:
    """Set ``handle`` as the page does (value, then its callbacks with a client) and wait for them."""
    if value is not None:
        handle._impl.value = value
    loop = app.server.get_event_loop()
    for cb in list(handle._impl.update_cb):
        out = cb(viser.GuiEvent(client=PAGE, client_id=1, target=handle))
        if asyncio.iscoroutine(out):
            asyncio.run_coroutine_threadsafe(out, loop).result(10)


@pytest.fixture(scope="module")
def app():
    a = default_app(port=0, repeat=False)
    a.notes = []
    a.notifier = lambda client, title, body, **kw: a.notes.append((title, body))
    a.runner.run_steps(120)
    yield a
    a.server.stop()


def refresh(app) -> None:
    latest = app.runner.published
    app.update_once(app.cursor.shown(latest), live=app.cursor.live)
    app.timeline_controls.update(latest)


def test_the_page_moves_the_cursor_and_every_panel_follows(app):
    tc = app.timeline_controls
    from_page(app, tc.slider, 0.0805)
    assert app.cursor.t_s == pytest.approx(0.080)  # the step at or before
    refresh(app)
    assert "t = 0.0800 s ·" in app.status.content  # 0.1 ms, in the status line
    assert tc.text.content.startswith("**Cursor t = 0.0800 s**") and not tc.live.disabled
    t_plot = np.asarray(app.panels.error.data[0])
    assert t_plot.max() == pytest.approx(0.080)  # the error plot ends at the cursor
    from_page(app, tc.steps, "+10 ms")
    refresh(app)
    assert app.cursor.t_s == pytest.approx(0.090) and "t = 0.0900 s ·" in app.status.content
    from_page(app, tc.live)
    refresh(app)
    assert app.cursor.live and tc.text.content.startswith("**Live** · t = 0.1200 s")


def test_a_cursor_outside_the_timeline_is_a_notification_naming_it(app):
    before = len(app.notes)
    from_page(app, app.timeline_controls.slider, 7.5)
    assert len(app.notes) == before + 1
    title, body = app.notes[-1]
    assert title == "Cannot move the time cursor" and "the timeline holds sim time 0.0010 s to" in body
    assert app.cursor.live  # nothing changed


def test_plus_1_ms_at_the_live_edge_of_a_paused_run_steps_the_simulation(app):
    app.runner.pause()
    app.runner.run_steps(0)
    app.cursor.go_live()
    from_page(app, app.timeline_controls.steps, "+1 ms")
    app.runner.run_steps(0)  # the queued single step reaches the sim thread's counter
    assert app.runner._single_steps == 1 and app.cursor.live
    app.runner._single_steps = 0


def test_a_recordings_seek_and_speed_name_their_ranges(app, tmp_path):
    from test_timeline import _square

    from evservo_app.logic.data_folder import DataFolder

    path = write_events(tmp_path / "square.npz", _square(), DVS128)
    app.replay.set_data_folder(DataFolder.at(tmp_path))
    from_page(app, app.replay.path, str(path))
    from_page(app, app.replay.replay_file)
    app.runner.run_steps(3)
    refresh(app)
    tc = app.timeline_controls
    assert tc.recording.visible and tc.seek.max == pytest.approx(0.3985)
    from_page(app, tc.seek, 0.2)
    assert app.runner.run_steps(0).snapshot.sim_time_s == pytest.approx(0.2)
    before = len(app.notes)
    from_page(app, tc.seek, 0.9)  # past the recording's end (typed, not dragged)
    app.runner.run_steps(0)
    assert "between 0 and 0.400 s of the recording; got 0.9" in app.notes[-1][1] and len(app.notes) == before + 1
    from_page(app, tc.speed, 3.0)
    assert app.runner.run_steps(0).time_scale == 3.0
    from_page(app, tc.speed, 9.0)
    assert "between 0.05× and 4× real time, got 9.0" in app.notes[-1][1]
    assert tc.speed.value == 3.0 and app.runner.time_scale == 3.0
    from_page(app, app.replay.back)
    assert app.runner.run_steps(0).time_scale == 1.0
