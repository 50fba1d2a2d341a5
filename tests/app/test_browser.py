"""The app in a real browser: Debian's chromium driven by playwright.

Starts the real app (real closed loop, sudden start) in this process on a free port,
opens the page, waits until it is connected, and checks: every panel and control is
there; the DVS image changes over time; moving the λ slider in the page changes the
core's λ; typing an out-of-range λ shows a notification and changes nothing; "Force
stage 3" puts the stage machine in stage 3; a second tab sees the same simulation and
closing it does not stop it; dragging the τ range slider while it runs moves the core's band.
Screenshots go to test-artifacts/ (look at them).

Select with ``-m browser``. Without /usr/bin/chromium the tests skip, except in CI
(CI=true), where that is a failure.
"""

from __future__ import annotations

import math

import pytest
from browser_util import ARTIFACTS, IMAGE_HASH_JS, connected_page, dismiss_webgl_notice, free_port, wait_for

from evservo_app.gui import panels
from evservo_app.logic import settings_map as sm
from evservo_app.main import default_app

pytestmark = pytest.mark.browser

BUTTONS = (
    "Play",
    "Pause",
    "Step",
    "Reset",
    "Force stage 1",
    "Force stage 2",
    "Force stage 3",
    "Auto switching",
    "Capture s_d",
)
LABELS = (
    "τ1 / τ2 (log10 µs)",
    "Band follows τ_b",
    "Noise filter",
    "filter window (ms)",
    "AVF window (ms)",
    "ε (ms)",
    "r (px)",
    "λ (1/s)",
    "λ classical (1/s)",
    "robot speed (×)",
    "Scenario",
    "Mode",
)
PANELS = (panels.LABEL_EVENTS, panels.LABEL_CLUSTERS, panels.LABEL_RGB)


@pytest.fixture(scope="module")
def app():
    a = default_app(host="127.0.0.1", port=free_port()).start()
    yield a
    a.stop()


@pytest.fixture(scope="module")
def page(browser, app):
    with connected_page(browser, app.url) as pg:
        yield pg


def dvs_image_hash(page):
    img = page.get_by_text(panels.LABEL_EVENTS, exact=True).locator("xpath=following-sibling::div//img")
    return img.evaluate(IMAGE_HASH_JS)


PAGE_INVENTORY_JS = """() => ({
  buttons: [...document.querySelectorAll('button')].map((b) => b.textContent.trim()),
  text: document.body.innerText,
  images: [...document.querySelectorAll('img')].map((img) => {
    const box = img.closest('div')?.parentElement;
    return box ? box.textContent.trim() : '';
  }),
  canvases: document.querySelectorAll('canvas').length,
  uplots: Object.keys(window.__viserTestpoints?.uplots ?? {}).length,
})"""


def test_every_panel_and_control_is_present(page, app):
    def inventory():
        inv = page.evaluate(PAGE_INVENTORY_JS)
        return inv if inv["uplots"] >= 2 and all(any(lbl in t for t in inv["images"]) for lbl in PANELS) else None

    inv = wait_for(inventory, 20, "the images and both uPlot charts")
    for name in BUTTONS:
        assert inv["buttons"].count(name) == 1, name
    for label in LABELS + (panels.TITLE_HIST, panels.TITLE_ERROR):
        assert label in inv["text"], label
    assert inv["canvases"] >= 3  # the 3D view (WebGL) and the two uPlot charts
    dismiss_webgl_notice(page)
    page.wait_for_timeout(1000)
    page.screenshot(path=str(ARTIFACTS / "app_overview.png"))


def test_the_dvs_image_changes_over_time(page, app):
    # the wall-clock limits only catch a hang: a loaded machine draws a frame in seconds, not ms
    first = wait_for(lambda: dvs_image_hash(page), 60, "the DVS image to load")
    t0 = app.runner.published.snapshot.sim_time_s

    def moved_on() -> bool:  # 0.3 s of simulation, or the scenario ended and repeated (its time starts again)
        t = app.runner.published.snapshot.sim_time_s
        return t > t0 + 0.3 or t < t0

    wait_for(moved_on, 120, "0.3 s of simulation")
    second = wait_for(lambda: (h := dvs_image_hash(page)) and h != first and h, 60, "a different DVS image")
    assert second != first
    # A picture of the event servo at work: Reset (from the page), then stage 2 with a valid AVF.
    resets = app.runner.resets
    page.get_by_role("button", name="Reset").click()
    # counted, not inferred from the clock: a loaded machine may step past any time threshold
    # between two polls, and a click reaches the sim thread only after the websocket and the drain
    wait_for(lambda: app.runner.resets > resets, 60, "the reset")

    def servoing_on_events(snap) -> bool:
        return snap.stage == 2 and snap.pipeline_result is not None and snap.pipeline_result.avf is not None

    def outcome():  # one snapshot read once: the next may already be past stage 2
        snap = app.runner.published.snapshot
        if servoing_on_events(snap):
            return "stage 2 with a valid AVF"
        return "the run ended without it" if snap.sim_time_s > duration_s else None

    # judged in simulated time: stage 2 within the scenario's run; the wall-clock limit only catches a hang
    duration_s = app.runner.duration_s
    assert wait_for(outcome, 300, "the run") == "stage 2 with a valid AVF"
    app.runner.pause()  # the picture of that moment: a loaded page can draw a second behind the loop
    wait_for(lambda: not app.runner.published.playing, 30, "the pause")
    if app.runner.published.snapshot.stage == 2:  # (it may have reached stage 3 before the pause)
        page.get_by_text("Stage 2 · AVF servo").first.wait_for(timeout=60_000)
    page.wait_for_timeout(500)
    page.screenshot(path=str(ARTIFACTS / "app_stage2_avf.png"))
    app.runner.play()


def test_moving_the_lambda_slider_changes_the_core(page, app):
    handle = app.controls.handles["lambda"]
    before = app.runner.published.snapshot.lambda_per_s
    slider = page.locator(f'[id="{handle._impl.uuid}"]')
    slider.scroll_into_view_if_needed()  # below the fold since the τ fields and Defaults joined the panel
    box = slider.bounding_box()
    assert box["y"] + box["height"] <= page.viewport_size["height"], box
    page.mouse.click(box["x"] + 0.8 * box["width"], box["y"] + box["height"] / 2)  # 80 % along the track
    wait_for(lambda: handle.value != before, 10, "the page to send the slider's new value")
    new = handle.value
    lo, hi = handle.min, handle.max
    assert abs(new - (lo + 0.8 * (hi - lo))) <= 0.1 * (hi - lo)  # about 80 % along the track
    wait_for(lambda: app.runner.published.snapshot.lambda_per_s == new, 10, "the core to take λ at the next step")


def test_out_of_range_lambda_shows_a_notification_and_changes_nothing(page, app):
    handle = app.controls.handles["lambda"]
    before = app.runner.published.snapshot.lambda_per_s
    number = page.locator(f'[id="{handle._impl.uuid}"]').locator("xpath=..").locator("input:not([type=hidden])").last
    number.fill("999")
    note = page.get_by_text(f"between {handle.min:g} and {handle.max:g}")
    note.first.wait_for(timeout=10_000)
    page.screenshot(path=str(ARTIFACTS / "app_bad_input.png"))
    steps = app.runner.published.snapshot.step_index
    wait_for(lambda: app.runner.published.snapshot.step_index > steps + 2, 10, "a few more steps")
    assert app.runner.published.snapshot.lambda_per_s == before
    assert handle.value == before


PAUSE_AND_STATUS_JS = """() => {
  const pause = [...document.querySelectorAll('button')].find((b) => b.textContent.trim() === 'Pause');
  const status = [...document.querySelectorAll('p')].find((p) => p.textContent.includes('Real-time factor'));
  return pause && status ? [pause.getBoundingClientRect().y, status.textContent.slice(0, 9)] : null;
}"""


def test_the_run_buttons_stay_put_while_the_status_text_changes(page, app):
    """The status block's lines change length at every stage switch; the controls below must not move
    (they did: a click meant for Pause landed on Play while a longer line wrapped)."""
    seen_y, seen_stage = set(), set()

    def sample():
        got = page.evaluate(PAUSE_AND_STATUS_JS)
        if got:
            seen_y.add(round(got[0], 1))
            seen_stage.add(got[1])
        return len(seen_stage) >= 2  # at least one stage switch reached the page

    wait_for(sample, 180, "two stages in the page's status line")
    assert len(seen_y) == 1, (seen_y, seen_stage)


def test_force_stage_3_puts_the_stage_machine_in_stage_3(page, app):
    page.get_by_role("button", name="Force stage 3").click()
    # stage 3 alone can come from automatic switching first: wait for the forced one
    wait_for(lambda: app.runner.published.snapshot.stage_forced, 10, "the forced stage in the core")
    assert app.runner.published.snapshot.stage == 3
    page.get_by_text("Stage 3 · classical servo (forced)").wait_for(timeout=10_000)
    page.wait_for_timeout(1500)
    page.screenshot(path=str(ARTIFACTS / "app_stage3.png"))
    page.get_by_role("button", name="Auto switching").click()
    wait_for(lambda: not app.runner.published.snapshot.stage_forced, 10, "automatic switching again")


def test_a_second_tab_sees_the_same_simulation_and_closing_it_stops_nothing(browser, page, app):
    other = browser.new_page(viewport={"width": 1200, "height": 800})
    other.goto(app.url)
    other.get_by_text("Real-time factor").wait_for(timeout=30_000)
    lam = f"{app.controls.handles['lambda'].value:g}"
    handle = app.controls.handles["lambda"]
    number = other.locator(f'[id="{handle._impl.uuid}"]').locator("xpath=..").locator("input:not([type=hidden])").last
    wait_for(lambda: number.input_value() == lam, 10, "the second tab to show the same λ")
    other.close()
    seq = app.runner.published.seq
    wait_for(lambda: app.runner.published.seq > seq + 10, 10, "the simulation to go on after the tab closed")
    assert app.runner.alive


MOVES = 8
STEP_PX = 8.0


def thumb_centre(page, uuid: str, index: int) -> tuple[float, float]:
    box = page.locator(f'[id="{uuid}"] .multi-slider-thumb').nth(index).bounding_box()
    return box["x"] + box["width"] / 2, box["y"] + box["height"] / 2


def test_dragging_the_tau_slider_while_it_runs_moves_the_core_band(page, app):
    """The τ range slider dragged while the simulation runs (issue 21: it snapped back): the mouse down,
    several moves, up while the sim thread steps; the core's τ1 follows the drag to where it ended, the
    handle is still there after many more GUI updates (no snap back), and the τ1 field shows the same band
    in ms. Screenshot: test-artifacts/app_tau_drag.png."""
    # Past the loop's first steps (and the compilation at the first sudden start): counted in steps.
    wait_for(lambda: app.runner.published.snapshot.sim_time_s > 1.0, 300, "1 s of simulation")
    slider = app.controls.taus
    uuid = slider._impl.uuid
    page.locator(f'[id="{uuid}"]').scroll_into_view_if_needed()  # earlier tests may have scrolled the panel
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


def test_replaying_the_real_recording_from_the_page(page, app, short_recording):
    # open the folder; by the element's own click: the panel re-lays out while the run plays (the Timeline's
    # strip redraws), and playwright's scroll-into-view waits for a still page that a running app never is
    page.get_by_text("Replay a recording", exact=True).evaluate("e => e.click()")
    box = page.locator(f'input[value="{app.replay.path.value}"]')  # 'File on the server' (a mantine id, not ours)
    box.fill(str(short_recording))
    wait_for(lambda: app.replay.path.value == str(short_recording), 10, "the path to reach the server")
    page.get_by_role("button", name="Replay file").click()
    page.get_by_text(f"Replaying {short_recording}").wait_for(timeout=20_000)
    assert app.runner.replaying
    page.get_by_text(" of 6.18 s, 130,114 events").first.wait_for(timeout=10_000)
    # Pause where the pen moves (a display window of > 1500 events) for the picture.
    wait_for(lambda: sum(len(r.events) for r in app.runner.published.window) > 1500, 20, "a busy part of the recording")
    page.get_by_role("button", name="Pause").click()
    page.get_by_text("events (paused)").first.wait_for(timeout=10_000)
    for folder in ("Stages", "Servo"):  # make room so that status line and replay folder show together
        page.get_by_text(folder, exact=True).evaluate("e => e.click()")  # a folder title: see test_browser.py
    page.get_by_text(f"Replaying {short_recording}").scroll_into_view_if_needed()
    dismiss_webgl_notice(page)
    page.wait_for_timeout(800)
    page.screenshot(path=str(ARTIFACTS / "app_replay.png"))
    page.get_by_role("button", name="Back to simulation").click()
    wait_for(lambda: not app.runner.replaying, 10, "the simulation again")
    page.get_by_role("button", name="Play", exact=True).click()
    page.get_by_text("Real-time factor").wait_for(timeout=10_000)
