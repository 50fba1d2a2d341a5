"""The τ range slider dragged in a real browser while the simulation runs (issue 21: it snapped back).

Starts the real app (real closed loop, sudden start, real-time pacing), waits until the loop runs past
its first steps, then drags the τ1 handle with the mouse (down, several moves, up) while the sim
thread steps, and checks that the core's τ1 follows the drag to where it ended, that the handle is
still there after many more GUI updates (no snap back), and that the τ1 field shows the same band in
ms. Screenshot: test-artifacts/app_tau_drag.png (look at it).

Select with ``-m browser``. Without /usr/bin/chromium the test skips, except in CI (CI=true).
"""

from __future__ import annotations

import math

import pytest
from browser_util import ARTIFACTS, CHROMIUM_ARGS, chromium_or_skip, dismiss_webgl_notice, free_port
from test_browser import wait_for

from evservo_app.logic import settings_map as sm
from evservo_app.main import default_app

pytestmark = pytest.mark.browser

MOVES = 8
STEP_PX = 8.0


@pytest.fixture(scope="module")
def browser():
    exe = chromium_or_skip()
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=str(exe), args=CHROMIUM_ARGS)
        yield b
        b.close()


@pytest.fixture(scope="module")
def app():
    a = default_app(host="127.0.0.1", port=free_port()).start()
    yield a
    a.stop()


def thumb_centre(page, uuid: str, index: int) -> tuple[float, float]:
    box = page.locator(f'[id="{uuid}"] .multi-slider-thumb').nth(index).bounding_box()
    return box["x"] + box["width"] / 2, box["y"] + box["height"] / 2


def test_dragging_the_tau_slider_while_it_runs_moves_the_core_band(browser, app):
    ARTIFACTS.mkdir(exist_ok=True)
    page = browser.new_page(viewport={"width": 1600, "height": 1000})
    try:
        page.goto(app.url)
        page.get_by_text("Real-time factor").wait_for(timeout=60_000)
        # Past the loop's first steps (and the compilation at the first sudden start): counted in steps.
        wait_for(lambda: app.runner.published.snapshot.sim_time_s > 1.0, 300, "1 s of simulation")
        slider = app.controls.taus
        uuid = slider._impl.uuid
        track = page.locator(f'[id="{uuid}"] .multi-slider-track-container').bounding_box()
        x, y = thumb_centre(page, uuid, 0)
        steps_before, settings_before = app.runner.steps_done, app.runner.published.settings
        page.mouse.move(x, y)
        page.mouse.down()
        for k in range(1, MOVES + 1):
            page.mouse.move(x - STEP_PX * k, y)
        page.mouse.up()
        end_x = x - STEP_PX * MOVES
        assert app.runner.steps_done > steps_before  # the simulation ran during the drag
        # Where the drag ended, read off the track as the page does (viser's MultiSlider, step 0.01).
        fraction = (end_x - track["x"]) / track["width"]
        expected = round((sm.LOG_TAU_MIN + fraction * (sm.LOG_TAU_MAX - sm.LOG_TAU_MIN)) / sm.LOG_TAU_STEP)
        expected *= sm.LOG_TAU_STEP

        def core_tau1_at_the_end():
            s = app.runner.published.settings
            return s is not settings_before and abs(math.log10(s.pipeline.classify.tau1_us) - expected) <= 0.011

        wait_for(core_tau1_at_the_end, 60, f"the core's τ1 at 10^{expected:.2f} µs")
        settings = app.runner.published.settings
        assert settings.stages.band_fixed_by_user
        assert abs(slider.value[0] - expected) <= 0.011
        # No snap back: after many more GUI updates (counted) the handle is where the drag left it.
        updates = app.updates
        wait_for(lambda: app.updates > updates + 40, 120, "40 more GUI updates")
        after_x, _ = thumb_centre(page, uuid, 0)
        assert abs(after_x - end_x) <= 3.0, (after_x, end_x)
        assert abs(slider.value[0] - expected) <= 0.011
        field = page.locator(f'[id="{app.controls.tau_ms[1]._impl.uuid}"]')
        shown_ms = settings.pipeline.classify.tau1_us / 1000
        wait_for(lambda: abs(float(field.input_value() or "nan") - shown_ms) < 1e-3, 30, "the τ1 field in ms")
        page.get_by_text("τ1 (ms)").scroll_into_view_if_needed()
        from playwright.sync_api import TimeoutError as PlaywrightTimeout

        try:  # cosmetic, for the screenshot only: a swamped software-rendered page may not take the click
            dismiss_webgl_notice(page)
        except PlaywrightTimeout:
            pass
        page.wait_for_timeout(300)
        page.screenshot(path=str(ARTIFACTS / "app_tau_drag.png"))
    finally:
        page.close()
