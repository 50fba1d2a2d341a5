"""Issue 21 in a real browser (Debian's chromium through playwright): settings exported as a TOML download
and uploaded back hold in the controls; a bad file is one notification; the page says "Warming up" until
the simulation's first step and the running state after it.

Judged by state, never by the clock: the first step of the warming-up app is held on an event until the
page has shown "Warming up", then released; every wait is for a state, with a generous bound.
Screenshots go to test-artifacts/ (look at them). Select with ``-m browser``.
"""

from __future__ import annotations

import threading

import pytest
import tomllib
from browser_util import ARTIFACTS, dismiss_webgl_notice, free_port, wait_for

from evservo_app.logic.status import WARMING_UP

pytestmark = [pytest.mark.browser, pytest.mark.timeout(600)]


def number_box(page, handle):
    """The number field beside a slider (the one a user types into)."""
    return page.locator(f'[id="{handle._impl.uuid}"]').locator("xpath=..").locator("input:not([type=hidden])").last


def type_into(page, app, key: str, value: float) -> None:
    handle = app.controls.handles[key]
    box = number_box(page, handle)
    box.fill(f"{value:g}")
    wait_for(lambda: handle.value == value, 20, f"the page to send {key} = {value}")


class GatedLoop:
    """A real closed loop whose first step waits for ``gate``: the page must say "Warming up" meanwhile."""

    def __init__(self, loop, gate: threading.Event) -> None:
        self._loop, self._gate = loop, gate

    def __getattr__(self, name):
        return getattr(self._loop, name)

    def step(self):
        if not self._gate.wait(300):
            raise RuntimeError("the test never released the first step")
        return self._loop.step()


def test_the_page_says_warming_up_until_the_first_step_then_runs(browser):
    from evservo_app.logic.scenarios import default_settings, scenario_names
    from evservo_app.main import App
    from evservo_app.race.plan import make_loop_factory

    ARTIFACTS.mkdir(exist_ok=True)
    gate = threading.Event()
    build = make_loop_factory()
    app = App(
        lambda name: GatedLoop(build(name), gate),
        default_settings("sudden-start"),
        scenario_names(),
        "sudden-start",
        host="127.0.0.1",
        port=free_port(),
    ).start()
    page = browser.new_page(viewport={"width": 1600, "height": 1000})
    try:
        page.goto(app.url)
        page.get_by_text(WARMING_UP).first.wait_for(timeout=60_000)
        assert app.runner.steps_done == 0 and not app.ready.is_set()  # held: no snapshot of a step yet
        assert page.get_by_text("Real-time factor: –").count() == 1
        dismiss_webgl_notice(page)
        page.screenshot(path=str(ARTIFACTS / "app_warming_up.png"))
        gate.set()
        assert app.wait_ready(120)  # what `evservo app` waits for before it prints the URL
        page.get_by_text(WARMING_UP).first.wait_for(state="detached", timeout=60_000)
        page.get_by_text("Real-time factor").first.wait_for(timeout=30_000)
        wait_for(lambda: app.runner.published.snapshot.sim_time_s > 0.2, 120, "the simulation to run")
        page.get_by_text("· scenario sudden-start").first.wait_for(timeout=30_000)
        assert "t = 0.0000 s" not in page.locator("body").inner_text() or app.runner.steps_done > 0
        page.screenshot(path=str(ARTIFACTS / "app_running_after_warmup.png"))
    finally:
        page.close()
        gate.set()
        app.stop()


@pytest.fixture(scope="module")
def app():
    from evservo_app.main import default_app

    a = default_app(host="127.0.0.1", port=free_port()).start()
    yield a
    a.stop()


def test_export_then_upload_back_holds_the_exported_values(browser, app, tmp_path):
    ARTIFACTS.mkdir(exist_ok=True)
    page = browser.new_page(viewport={"width": 1600, "height": 1000}, accept_downloads=True)
    try:
        page.goto(app.url)
        page.get_by_text("Real-time factor").first.wait_for(timeout=120_000)
        type_into(page, app, "lambda", 7.5)
        type_into(page, app, "eps", 80)
        wait_for(lambda: app.runner.published.settings.lambda_per_s == 7.5, 20, "λ in the loop")
        page.get_by_text("Settings file", exact=True).evaluate(
            "e => e.click()"
        )  # a folder title: see test_browser.py  # open the folder
        with page.expect_download(timeout=30_000) as download:
            page.get_by_role("button", name="Export settings (TOML)").click()
        saved = tmp_path / download.value.suggested_filename
        download.value.save_as(saved)
        assert saved.name == "sudden-start-settings.toml"
        data = tomllib.loads(saved.read_text(encoding="utf-8"))["scenario"]
        assert data["lambda_per_s"] == 7.5 and data["pipeline"]["cluster"]["eps_us"] == 80_000  # ms → µs

        type_into(page, app, "lambda", 2)  # away from the exported values
        type_into(page, app, "eps", 50)
        generation = app.runner.published.generation
        page.locator(f'[id="file_upload_{app.settings_file.upload._impl.uuid}"]').set_input_files(str(saved))
        page.get_by_text("Settings loaded").first.wait_for(timeout=30_000)
        lam, eps = (number_box(page, app.controls.handles[k]) for k in ("lambda", "eps"))
        wait_for(lambda: lam.input_value() == "7.5" and eps.input_value() == "80", 30, "the page's boxes to show them")
        wait_for(lambda: app.runner.published.settings.lambda_per_s == 7.5, 20, "λ back in the loop")
        assert app.runner.published.settings.pipeline.cluster.eps_us == 80_000
        assert app.runner.published.generation == generation  # the same run went on
        dismiss_webgl_notice(page)
        page.get_by_text("Settings file", exact=True).scroll_into_view_if_needed()
        page.screenshot(path=str(ARTIFACTS / "app_settings_loaded.png"))

        bad = tmp_path / "typo.toml"
        bad.write_text('[scenario]\nextends = "sudden-start"\nlambdaa_per_s = 3\n')
        before = app.runner.published.settings
        page.locator(f'[id="file_upload_{app.settings_file.upload._impl.uuid}"]').set_input_files(str(bad))
        note = page.get_by_text("scenario.lambdaa_per_s is not a known key; did you mean scenario.lambda_per_s?")
        note.first.wait_for(timeout=30_000)
        assert page.get_by_text("Settings file not loaded").count() >= 1
        page.screenshot(path=str(ARTIFACTS / "app_settings_bad_file.png"))
        steps = app.runner.published.snapshot.step_index
        wait_for(lambda: app.runner.published.snapshot.step_index > steps + 2, 30, "the server to go on stepping")
        assert app.runner.published.settings == before and app.runner.alive
        assert lam.input_value() == "7.5"
    finally:
        page.close()
