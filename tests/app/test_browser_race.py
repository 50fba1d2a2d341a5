"""Race mode in a real browser (Debian chromium through playwright): ticking "Race mode" in the page
starts two arms over the same sudden start; both arms move, both error curves of the race plot
update in the page, both race columns' images change, the achieved real-time factor is shown (marked
when it falls behind), and the verdict line appears. Screenshots of
the race and of the tracker's clusters go to test-artifacts/ (docs/images/ with EVSERVO_DOCS_IMAGES=1).

Select with ``-m browser``; without /usr/bin/chromium it skips (fails in CI), as tests/app/test_browser.py.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np
import pytest
from browser_util import ARTIFACTS, IMAGE_HASH_JS, connected_page, dismiss_webgl_notice, free_port, wait_for

from evservo_app.main import default_app

pytestmark = pytest.mark.browser

DOCS_IMAGES = Path(__file__).resolve().parents[2] / "docs" / "images"
OUT = DOCS_IMAGES if os.environ.get("EVSERVO_DOCS_IMAGES") == "1" else ARTIFACTS
"""Screenshots go to test-artifacts/; with EVSERVO_DOCS_IMAGES=1 they replace docs/images/race.png and
tracker_clusters.png (look at them before committing)."""

RACE_PLOT_JS = """(uuid) => {
  const tp = window.__viserTestpoints?.uplots?.[uuid];
  if (!tp) return null;
  const d = tp.chart.data;
  const max = (a) => { let m = 0; for (const v of a) if (v > m) m = v; return m; };
  return { n: d[0].length, tmax: max(d[0]), a: max(d[1]), b: max(d[2]) };
}"""


def race_image_hash(page, arm: str):
    img = page.get_by_text(f"Race arm {arm} · active camera", exact=True).locator("xpath=following-sibling::div//img")
    return img.evaluate(IMAGE_HASH_JS)


def test_race_mode_in_the_browser(browser, tmp_path):
    app = default_app(host="127.0.0.1", port=free_port(), repeat=False).start()
    try:
        with connected_page(browser, app.url, timeout_ms=30_000, height_px=1000) as page:
            page.get_by_text("Stages", exact=True).evaluate(
                "e => e.click()"
            )  # a folder title: see test_browser.py  # fold Stages and Pipeline away: the Race folder shows
            page.get_by_text("Pipeline", exact=True).evaluate("e => e.click()")  # a folder title: see test_browser.py
            app.runner.pause()  # the race is built paused, so that the page is ready before the start
            page.get_by_text("Race mode", exact=True).click()  # the checkbox's label, in the page
            wait_for(lambda: app.runner.published.race is not None, 30, "the race loop")
            assert app.runner.published.snapshot.sim_time_s == 0.0
            race = app.runner.published.race
            q0 = (np.array(app.runner.published.snapshot.q), np.array(race.b_snapshot.q))
            page.get_by_text("Race arm A · active camera").wait_for(timeout=20_000)
            first = {
                arm: wait_for(lambda arm=arm: race_image_hash(page, arm), 20, f"arm {arm}'s image") for arm in "AB"
            }
            uuid = app.race.plot._impl.uuid
            early = wait_for(lambda: page.evaluate(RACE_PLOT_JS, uuid), 20, "the race plot in the page")
            dismiss_webgl_notice(page)
            app.runner.play()

            # Just after the start: the tracker's clusters, with their velocity, in a picture.
            wait_for(lambda: app.runner.published.race.first_s[0] is not None, 60, "arm A's first command")
            app.runner.pause()  # from here, not the page: a click waits for the busy page, the arm does not
            wait_for(lambda: not app.runner.published.playing, 10, "the pause")
            page.wait_for_timeout(1200)
            OUT.mkdir(exist_ok=True)
            column = page.get_by_text("Race arm A · active camera", exact=True).locator("xpath=following-sibling::div")
            column.screenshot(path=str(OUT / "tracker_clusters.png"))
            app.runner.play()

            page.get_by_text("responded first").first.wait_for(timeout=60_000)  # the verdict line, in the page
            wait_for(lambda: None not in app.runner.published.race.first_s, 60, "both first commands")

            def moved():
                pub = app.runner.published
                return min(
                    np.abs(np.array(pub.snapshot.q) - q0[0]).max(),
                    np.abs(np.array(pub.race.b_snapshot.q) - q0[1]).max(),
                )

            wait_for(lambda: moved() > 1e-3, 60, "both arms to move (1 mrad on some joint)")
            # the achieved real-time factor of the race is on screen, marked when it falls behind real time
            status = page.locator("p", has_text="Real-time factor:").first
            shown = wait_for(lambda: re.search(r"Real-time factor: (\d+\.\d\d)×", status.inner_text()), 20, "the RTF")
            rtf = float(shown.group(1))
            assert 0.0 < rtf < 5.0, status.inner_text()
            if rtf < 0.9:
                assert "slower than real time" in status.inner_text(), status.inner_text()
            later = wait_for(
                lambda: (d := page.evaluate(RACE_PLOT_JS, uuid)) and d["tmax"] > early["tmax"] + 0.2 and d,
                30,
                "the race plot to update",
            )
            assert later["a"] > 0 and later["b"] > 0, f"both error curves have data: {later}"
            for arm in "AB":
                wait_for(lambda arm=arm: race_image_hash(page, arm) not in (None, first[arm]), 20, f"arm {arm} anew")
            # paused first: the verdict's largest errors change with every step while it runs
            app.runner.pause()
            wait_for(lambda: not app.runner.published.playing, 10, "the pause")
            verdict = app.runner.published.race.verdict.replace("**", "").replace("  \n", "\n")  # a hard break: <br>
            rendered = re.sub(r"\\(.)", r"\1", verdict)  # as shown
            verdict_line = page.locator("p", has_text="responded first").first
            text = wait_for(lambda: (t := verdict_line.inner_text()) == rendered and t, 30, "the page's verdict")
            assert "ms after the start" in text and "sooner" in text, text
            assert "held, largest error" in text or "lost it" in text, text  # who held, on its own line
            page.wait_for_timeout(2000)
            page.screenshot(path=str(OUT / "race.png"))
    finally:
        app.stop()
