"""The timeline in a real browser (issue 21 item 3, done when "the timeline scrubs a race with its
markers"): a race runs past the sudden start, is paused; in the page the cursor jumps to the onset marker,
steps −1 ms, +10 ms and −10 ms, and the time label (0.1 ms), the status line, both race columns and the 3D
view follow the step at the cursor; Live returns to the running simulation. Judged by state (the cursor,
what the page shows, what the server sent), never by wall clock. Screenshots go to test-artifacts/.

Select with ``-m browser``; without /usr/bin/chromium it skips (fails in CI), as tests/app/test_browser.py.
"""

from __future__ import annotations

import re

import numpy as np
import pytest
from browser_util import ARTIFACTS, connected_page, dismiss_webgl_notice, free_port, wait_for
from test_browser_race import RACE_PLOT_JS, race_image_hash

from evservo_app.main import default_app

pytestmark = pytest.mark.browser


def cursor_label(page) -> str:
    return page.locator("p", has_text=re.compile(r"^(Live|Cursor t =)")).first.inner_text()


def scene_q(app) -> np.ndarray:
    """The arm A joint positions the 3D view last sent (its Scene3D's state starts with q)."""
    return np.asarray(app.scene._last_state[:7])


def test_the_timeline_scrubs_a_race_with_its_markers(browser):
    app = default_app(host="127.0.0.1", port=free_port(), repeat=False).start()
    try:
        with connected_page(browser, app.url, timeout_ms=60_000, height_px=1100) as page:
            app.runner.pause()  # a quiet page for the clicks (software WebGL on a loaded machine)
            wait_for(lambda: not app.runner.published.playing, 10, "the pause")
            for folder in ("Stages", "Pipeline"):  # fold them away: the Race folder shows
                page.get_by_text(folder, exact=True).click(no_wait_after=True)
            page.get_by_text("Race mode", exact=True).click(no_wait_after=True)
            wait_for(lambda: app.runner.published.race is not None, 60, "the race loop")
            dismiss_webgl_notice(page)
            app.runner.play()
            pub = lambda: app.runner.published  # noqa: E731
            wait_for(
                lambda: None not in pub().race.first_s and pub().snapshot.sim_time_s > 0.6, 180, "both first commands"
            )
            app.runner.pause()
            wait_for(lambda: not app.runner.published.playing, 10, "the pause")
            race = app.runner.published.race
            onset = race.onset_s
            kinds = {(m.kind, m.arm) for m in app.timeline.markers()}
            assert {("onset", None), ("first command", "A"), ("first command", "B")} <= kinds

            # Jump to the onset marker from the page's dropdown.
            page.get_by_role("combobox", name="Jump to marker").click()
            page.get_by_role("option", name=re.compile("onset")).click()
            wait_for(lambda: app.cursor.t_s == pytest.approx(onset), 20, "the cursor at the onset")
            wait_for(lambda: cursor_label(page).startswith(f"Cursor t = {onset:.4f} s"), 20, "the page's time label")
            page.get_by_text(f"t = {onset:.4f} s ·").first.wait_for(timeout=20_000)  # the status line, 0.1 ms
            entry = app.timeline.at(onset)
            wait_for(lambda: np.allclose(scene_q(app), entry.snapshot.q), 20, "the 3D view at the onset")
            hashes = {arm: wait_for(lambda arm=arm: race_image_hash(page, arm), 20, f"arm {arm}") for arm in "AB"}
            page.get_by_text("Cursor t (s)", exact=True).scroll_into_view_if_needed()  # the folder in the picture
            page.wait_for_timeout(800)
            page.screenshot(path=str(ARTIFACTS / "timeline_onset.png"))

            # Steps: −1 ms, +10 ms, −10 ms, each a step of the timeline the page and the 3D view follow.
            seen_a = {hashes["A"]}
            for button, want in (("−1 ms", onset - 0.001), ("+10 ms", onset + 0.009), ("−10 ms", onset - 0.001)):
                page.get_by_role("button", name=button, exact=True).click()
                wait_for(lambda want=want: abs(app.cursor.t_s - want) < 1e-6, 20, f"the cursor at {want:.4f} s")
                page.get_by_text(f"Cursor t = {want:.4f} s").wait_for(timeout=20_000)
                entry = app.timeline.at(want)
                wait_for(lambda e=entry: np.allclose(scene_q(app), e.snapshot.q), 20, "the 3D view at the cursor")
                seen_a.add(wait_for(lambda: race_image_hash(page, "A"), 20, "arm A's image"))
                wait_for(  # the race plot ends at the cursor (one sample per 5 ms of sim time)
                    lambda want=want: (
                        (d := page.evaluate(RACE_PLOT_JS, app.race.plot._impl.uuid))
                        and want - 0.0051 <= d["tmax"] <= want + 1e-9
                    ),
                    20,
                    f"the race plot up to {want:.4f} s",
                )
            assert len(seen_a) >= 2, "arm A's event image changes with the cursor"
            # After the first command: the arm has moved since the onset, and the page's verdict says so.
            first_b = onset + race.first_s[1]
            app.timeline_controls.seek_cursor(first_b + 0.010)
            page.get_by_text(f"Cursor t = {app.cursor.t_s:.4f} s").wait_for(timeout=20_000)
            later = app.timeline.at(first_b + 0.010)
            wait_for(lambda: np.allclose(scene_q(app), later.snapshot.q), 20, "the 3D view after the first command")
            assert np.abs(later.snapshot.q - app.timeline.at(onset).snapshot.q).max() > 0
            page.screenshot(path=str(ARTIFACTS / "timeline_after_first_command.png"))

            # Live again: the running simulation.
            page.get_by_role("button", name="Live", exact=True).click()
            wait_for(lambda: app.cursor.live, 20, "live")
            page.get_by_text("Live · t = ").first.wait_for(timeout=20_000)
            newest = app.runner.published.snapshot
            wait_for(lambda: np.allclose(scene_q(app), newest.q), 20, "the 3D view at the newest step")
    finally:
        app.stop()
