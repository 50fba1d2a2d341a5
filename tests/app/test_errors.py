"""Every error of the sim thread, a callback or a reader reaches the tab that caused it (or every tab)
as a notification, and the server log — through the app's real Notifier, not a patched sink."""

from __future__ import annotations

import asyncio
import logging
from dataclasses import replace

import pytest
from browser_util import FakeLoop, wait_for

from evservo.loop import LoopSettings
from evservo_app.logic.notify import Notifier, describe, guarded
from evservo_app.main import App


class FakeClient:
    """Records the notifications a viser ClientHandle would show."""

    def __init__(self) -> None:
        self.notes: list[tuple[str, str]] = []

    def add_notification(self, title, body, **kwargs) -> None:
        self.notes.append((title, body))


class RefusingLoop(FakeLoop):
    def capture_sd(self) -> None:
        raise RuntimeError("capture_sd: no features to capture")

    def apply(self, settings) -> None:
        if settings.lambda_per_s == 42.0:
            raise ValueError("λ = 42 is refused by this loop")
        super().apply(settings)


@pytest.fixture
def app():
    a = App(lambda name: RefusingLoop(LoopSettings()), LoopSettings(), ("fake",), "fake", port=0, realtime=False)
    a.runner.repeat = False
    yield a
    a.server.stop()


def test_a_failing_command_reaches_the_tab_that_asked_and_the_log(app, caplog):
    tab, other = FakeClient(), FakeClient()
    with caplog.at_level(logging.ERROR, logger="evservo.app"):
        app.runner.submit("capture s_d", lambda loop: loop.capture_sd(), tab)
        app.runner.run_steps(1)
    assert tab.notes == [("Could not capture s_d", "capture_sd: no features to capture")]
    assert other.notes == []
    assert any("Could not capture s_d" in r.getMessage() and r.exc_info for r in caplog.records)  # with traceback


def test_settings_that_cannot_be_applied_reach_the_tab_that_sent_them(app):
    tab = FakeClient()
    app.runner.request_settings(replace(LoopSettings(), lambda_per_s=42.0), tab)
    app.runner.run_steps(1)
    assert tab.notes == [("Settings not applied", "λ = 42 is refused by this loop")]


def test_a_failing_step_reaches_every_tab_when_nobody_asked(app, monkeypatch):
    tabs = {1: FakeClient(), 2: FakeClient()}
    monkeypatch.setattr(app.server, "get_clients", lambda: tabs)
    app.runner._loop.fail_at = app.runner._loop.steps + 1
    app.runner.run_steps(1)
    for tab in tabs.values():
        assert tab.notes and tab.notes[0][0].startswith("Simulation step failed") and "fake failure" in tab.notes[0][1]


def test_the_sim_thread_reports_through_the_app_while_running(app, monkeypatch):
    tab = FakeClient()
    app.runner.start()
    try:
        app.runner.submit("explode", lambda loop: 1 / 0, tab)
        wait_for(lambda: tab.notes, what="the notification")
        assert tab.notes[0] == ("Could not explode", "ZeroDivisionError: division by zero")
        assert app.runner.alive
    finally:
        app.runner.stop()


def test_a_guarded_callback_never_raises_into_viser():
    notes = []

    def boom(client):
        raise KeyError("x")

    cb = guarded(lambda client, title, body: notes.append((client, title, body)), "do it", boom)
    asyncio.run(cb(type("Event", (), {"client": "tab"})()))
    assert notes == [("tab", "Cannot do it", "KeyError: 'x'")]


def test_a_notifier_skips_a_closed_tab_and_throttles_repeats():
    class Gone:
        def add_notification(self, *a, **k):
            raise RuntimeError("client disconnected")

    tab = FakeClient()
    server = type("Server", (), {"get_clients": lambda self: {1: Gone(), 2: tab}})()
    notify = Notifier(server)
    notify(None, "Display update failed", "x", throttle_s=10.0)
    notify(None, "Display update failed", "x", throttle_s=10.0)
    assert tab.notes == [("Display update failed", "x")] and notify.sent == 1


def test_describe_keeps_a_value_errors_text_and_names_other_types():
    assert describe(ValueError("bad λ")) == "bad λ"
    assert describe(OSError(28, "No space left on device")) == "OSError: [Errno 28] No space left on device"
    assert describe(MemoryError()) == "MemoryError"
