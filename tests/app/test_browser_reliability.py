"""What a clumsy or hostile user does in a real browser reaches them as a word, and the server holds.

The app runs as ``evservo app --port 0`` in its own process (so its memory is its own), Debian's
chromium drives it through playwright: a Capture s_d that must fail shows its notification; a
server path outside the data folder gets the one refusal; text typed into a number box gets a
hint; a 200 MB upload is refused on its declared size while the server's peak memory (VmHWM)
stays far below what buffering it would take; an upload within the limit still replays; upload
names carrying HTML or markdown are shown as text in the uploading tab and in a watching one.
Screenshots go to test-artifacts/ (look at them).
"""

from __future__ import annotations

import contextlib
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
from browser_util import ARTIFACTS, connected_page, dismiss_webgl_notice

from evservo.io.aedat2 import read_aedat2_header

pytestmark = [pytest.mark.browser, pytest.mark.timeout(600)]

UPLOAD_LIMIT_BYTES = 64 * 2**20  # evservo_app.logic.replay_source.UPLOAD_LIMIT_BYTES
BIG_UPLOAD_BYTES = 200 * 10**6


def proc_status_kib(pid: int, key: str) -> int:
    """A ``/proc/PID/status`` figure in KiB (VmRSS: resident now; VmHWM: the peak so far)."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith(key + ":"):
            return int(line.split()[1])
    raise KeyError(key)


@pytest.fixture(scope="module")
def server(tmp_path_factory, request):
    data = tmp_path_factory.mktemp("data")
    from conftest import SHORT_RECORDING

    if SHORT_RECORDING.is_file():
        shutil.copy(SHORT_RECORDING, data / SHORT_RECORDING.name)
    code = "import sys; from evservo_app.cli import main; sys.exit(main())"
    log = tmp_path_factory.mktemp("log") / "server.log"
    with open(log, "w") as err:
        proc = subprocess.Popen(
            [sys.executable, "-c", code, "app", "--port", "0", "--data-dir", str(data)],
            stdout=subprocess.PIPE,
            stderr=err,
            text=True,
        )
    line = proc.stdout.readline()
    while line and not line.startswith("evservo app running at "):
        line = proc.stdout.readline()
    assert line, log.read_text()
    url = line.split("running at ")[1].split()[0]
    yield {"proc": proc, "url": url, "data": data, "log": log}
    proc.terminate()
    proc.wait(30)
    errors = [line for line in log.read_text().splitlines() if " ERROR " in line]
    assert all("Could not capture s_d" in line for line in errors), errors  # only the one provoked on purpose


@pytest.fixture(scope="module")
def page(browser, server):
    with connected_page(browser, server["url"], timeout_ms=60_000) as pg:
        yield pg


def open_replay_folder(page) -> None:
    if not page.get_by_role("button", name="Replay file").is_visible():
        page.get_by_text("Replay a recording", exact=True).evaluate(
            "e => e.click()"
        )  # a folder title: see test_browser.py
    page.get_by_role("button", name="Replay file").wait_for(timeout=10_000)


def test_a_capture_that_must_fail_shows_its_notification(page):
    page.get_by_role("button", name="Pause").click()
    page.wait_for_function(
        "() => [...document.querySelectorAll('button')].some((b) => b.textContent.trim() === 'Pause' && b.disabled)",
        timeout=10_000,
    )  # paused: no step runs between Reset and Capture
    page.get_by_role("button", name="Reset").click()  # t = 0: no AVF, no frame features yet
    page.get_by_role("button", name="Capture s_d").click()
    note = page.locator(".mantine-Notification-root", has_text="Could not capture s_d")
    note.first.wait_for(timeout=15_000)
    assert "no features to capture" in note.first.inner_text()
    dismiss_webgl_notice(page)
    page.wait_for_timeout(800)  # the notification has slid in
    page.screenshot(path=str(ARTIFACTS / "app_capture_refused.png"))
    page.get_by_role("button", name="Play", exact=True).click()


def test_a_server_path_outside_the_data_folder_gets_the_one_refusal(page):
    from conftest import SHORT_RECORDING

    if not SHORT_RECORDING.is_file():
        pytest.skip("the real recording is absent")
    open_replay_folder(page)
    box = page.locator(f'input[value="{SHORT_RECORDING.name}"]').element_handle()  # the folder's first name
    texts = []
    for name in ("/etc/passwd", "/etc/no-such-file", "../../../etc/passwd"):
        box.fill(name)
        page.wait_for_timeout(300)  # the text reaches the server
        page.get_by_role("button", name="Replay file").click()
        note = page.locator(".mantine-Notification-root", has_text=f"'{name}' is not a recording")
        note.first.wait_for(timeout=15_000)
        texts.append(note.first.inner_text().replace(name, "NAME"))
    assert len(set(texts)) == 1 and "root:" not in texts[0]
    page.screenshot(path=str(ARTIFACTS / "app_path_refused.png"))


def test_text_typed_into_a_number_box_gets_a_hint(page):
    # ε's box: a setting the run never moves (τ1's box, the first on the page, follows τ_b in stage 1)
    label = page.get_by_text("ε (ms)", exact=True).first
    box = label.locator("xpath=ancestor::*[.//input][1]").locator(".mantine-NumberInput-root input:not([type=hidden])")
    before = box.input_value()
    page.evaluate("() => { window.__evservoHintMs = 60000; }")  # software rendering: a screenshot takes seconds
    box.click()
    box.press_sequentially("ab")
    hint = page.locator("#evservo-number-hint")
    hint.wait_for(state="visible", timeout=5000)
    assert '"b" is not part of a number' in hint.inner_text() and "the value in force is kept" in hint.inner_text()
    assert box.input_value() == before
    page.screenshot(path=str(ARTIFACTS / "app_number_hint.png"))
    box.press("Escape")


def test_a_200_mb_upload_is_refused_at_once_with_the_servers_memory_bounded(page, server, tmp_path):
    pid = server["proc"].pid
    big = tmp_path / "huge.aedat"
    with open(big, "wb") as f:
        f.truncate(BIG_UPLOAD_BYTES)  # sparse: 200 MB to the browser, nothing on disk
    open_replay_folder(page)
    time.sleep(5)  # let the loop's own start-up allocations settle
    rss_before = proc_status_kib(pid, "VmRSS")
    page.locator('input[type="file"]').first.set_input_files(str(big))
    note = page.locator(".mantine-Notification-root", has_text="Upload refused")
    note.first.wait_for(timeout=60_000)
    assert "huge.aedat is 190.7 MiB, more than the upload limit of 64 MiB" in note.first.inner_text()
    page.screenshot(path=str(ARTIFACTS / "app_upload_refused.png"))
    page.wait_for_timeout(10_000)  # the browser goes on sending its parts: the server drops them
    peak_growth_mib = (proc_status_kib(pid, "VmHWM") - rss_before) / 1024
    print(f"server RSS before the upload {rss_before / 1024:.0f} MiB, peak growth {peak_growth_mib:.0f} MiB")
    assert peak_growth_mib < UPLOAD_LIMIT_BYTES / 2**20  # buffering it took 268 MiB before the guard
    assert page.locator('input[type="file"]').first.is_enabled()  # the upload button works again


def test_an_upload_within_the_limit_still_replays(page, server):
    from conftest import SHORT_RECORDING

    if not SHORT_RECORDING.is_file():
        pytest.skip("the real recording is absent")
    open_replay_folder(page)
    page.locator('input[type="file"]').first.set_input_files(str(SHORT_RECORDING))
    page.get_by_text(f"Replaying {SHORT_RECORDING.name}").wait_for(timeout=60_000)
    page.get_by_role("button", name="Back to simulation").click()
    page.get_by_text("Real-time factor").first.wait_for(timeout=10_000)


# Upload names that ran script or changed the page in every tab before file names were escaped
# (issue "Nothing a name can inject"); no '/' in them, since a name is cut to its base name. Raw HTML
# in one name and markdown in the other (markdown is not parsed inside an HTML block), so that two
# uploads try every attack: each leaves its own trace (an id, a link, an image) that INJECTED_JS finds.
HOSTILE_NAMES = [
    '<iframe srcdoc="<script>parent.alert(1)&lt;&#47;script>" id="pwn-iframe">'
    '<img id="pwn-img" src="x" onerror="alert(2)">'
    '<a id="pwn-a" href="javascript:alert(3)">click me<a>'
    '<style id="pwn-style">.mantine-AppShell-root, body{display:none !important}<style>'
    '<meta id="pwn-meta" http-equiv="refresh" content="0;url=about:blank">.aedat',
    "[pwn link](javascript:alert(4)) ![pwn image](pwn.png).aedat",
]

INJECTED_JS = """() => ({
    ids: [...document.querySelectorAll('[id^="pwn-"]')].map(e => e.id),
    js_links: document.querySelectorAll('a[href^="javascript"]').length,
    pwn_images: document.querySelectorAll('img[src*="pwn"], img[src="x"]').length,
    meta: document.querySelectorAll('meta[http-equiv]').length,
    hidden: getComputedStyle(document.body).display === 'none',
    url: location.href,
})"""


def test_upload_names_are_shown_as_text_in_the_uploading_and_a_watching_tab(page, server):
    from conftest import SHORT_RECORDING

    if not SHORT_RECORDING.is_file():
        pytest.skip("the real recording is absent")
    # The real recording's first 20,000 events (about 1 s; it replays in a loop): the names are under
    # test, not the file, and seven uploads of the whole 1 MB spent a minute in the websocket.
    header = read_aedat2_header(SHORT_RECORDING)
    content = SHORT_RECORDING.read_bytes()[: header.header_bytes + 8 * min(20_000, header.n_events)]
    watcher = page.context.browser.new_page()  # a second tab, its own session
    dialogs: list[str] = []
    for tab in (page, watcher):
        tab.on("dialog", lambda d: (dialogs.append(d.message), d.dismiss()))
    watcher.goto(server["url"])
    watcher.get_by_text("Real-time factor").first.wait_for(timeout=120_000)
    try:
        open_replay_folder(page)  # once: its title toggles, and the folder stays open between uploads
        for name in HOSTILE_NAMES:
            page.locator('input[type="file"]').first.set_input_files(
                files=[{"name": name, "mimeType": "application/octet-stream", "buffer": content}]
            )
            for tab in (page, watcher):  # the name reads as itself in both tabs, and nothing else happened
                tab.get_by_text(f"Replaying {name}").first.wait_for(timeout=120_000)
                found = tab.evaluate(INJECTED_JS)
                assert found["ids"] == [] and found["js_links"] == 0 and found["pwn_images"] == 0, (name, found)
                assert found["meta"] == 0 and not found["hidden"] and found["url"].startswith(server["url"]), found
            page.get_by_role("button", name="Back to simulation").click()
            page.get_by_text("Real-time factor").first.wait_for(timeout=10_000)
        page.wait_for_timeout(500)  # a dialog raised by the last one would have arrived by now
        assert dialogs == [], f"script ran in a tab: {dialogs}"
    finally:  # screenshots to look at; one that fails must not hide the failure that got us here
        with contextlib.suppress(Exception):
            page.screenshot(path=str(ARTIFACTS / "app_hostile_name_uploader.png"))
            watcher.screenshot(path=str(ARTIFACTS / "app_hostile_name_watcher.png"))
        watcher.close()
