"""Controls that work while it runs, without a browser: the app never writes back a value a control just
sent (counted on the messages the server queues for that control), the τ1/τ2 fields and the range
slider show one band, 'Band follows τ_b' shows the band in use, Defaults, and a change made while
paused reaches the panels without Play."""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_app import click, set_from_page
from viser import _messages

from evservo.loop import load_scenario
from evservo_app.logic import settings_map as sm
from evservo_app.logic.view import view_of
from evservo_app.main import default_app

pytestmark = pytest.mark.slow  # closed-loop runs of simulated seconds


class Outgoing:
    """Every value the server queues for one control (a write of the app, a resend), in order, with the
    value the page had sent last at that moment (``page_value``, kept by the test)."""

    def __init__(self, app, handle) -> None:
        self.uuid = handle._impl.uuid
        self.values: list[object] = []
        self.sent: list[tuple[object, object]] = []
        self.page_value: object = None
        ws = app.server.gui._websock_interface
        original = ws.queue_message

        def spy(message):
            if isinstance(message, _messages.GuiUpdateMessage) and message.uuid == self.uuid:
                if "value" in message.updates and message.excluded_self_client is None:
                    self.values.append(message.updates["value"])
                    self.sent.append((message.updates["value"], self.page_value))
            return original(message)

        ws.queue_message = spy


@pytest.fixture
def app():
    """A fresh app over the real closed loop (sudden start: the band follows τ_b), its threads not started."""
    a = default_app(port=0)
    a.notes = []
    a.controls._notify = lambda client, title, body: a.notes.append((title, body))
    yield a
    a.server.stop()


def run_until_band_placed(app, max_steps: int = 3000):
    """Step until stage 1 has placed a band of its own (judged in simulated steps, not wall time)."""
    start = sm.band_of(app.controls.settings)
    for _ in range(max_steps // 10):
        pub = app.runner.run_steps(10)
        app.update_once(pub)
        if pub.snapshot.band_us != start:
            return pub
    pytest.fail(f"stage 1 placed no band of its own within {max_steps} steps")


def test_dragging_the_range_slider_while_it_runs_never_writes_an_old_value_back(app):
    pub = run_until_band_placed(app)  # the app showed the band in use: it wrote the slider before the drag
    slider = app.controls.taus
    out = Outgoing(app, slider)
    drag = [(round(4.9 - 0.05 * k, 2), 5.8) for k in range(12)]  # τ1 from 79 ms down to 22 ms
    for value in drag:
        out.page_value = value
        set_from_page(app, slider, value)
        app.update_once(pub)  # the GUI shows a publish from before the sim thread took the value, as live
        assert slider.value == value
        pub = app.runner.run_steps(5)  # the sim runs between two values of the drag
        app.update_once(pub)
        assert slider.value == value
    # Nothing the server sent for the slider is anything but the value the page had sent last: at most
    # one resend (the app had written the slider just before the drag), of the page's own latest value.
    assert all(v == latest for v, latest in out.sent) and len(out.sent) <= 1, out.sent
    end = sm.band_from_log(drag[-1])
    assert pub.snapshot.band_us == end and pub.settings.stages.band_fixed_by_user
    assert app.controls.band_auto.value is False
    assert (app.controls.tau_ms[1].value, app.controls.tau_ms[2].value) == sm.ms_of_band(end)


def test_the_tau_fields_and_the_slider_show_one_band_and_refuse_bad_values(app):
    slider, f1, f2 = app.controls.taus, app.controls.tau_ms[1], app.controls.tau_ms[2]
    out1 = Outgoing(app, f1)
    set_from_page(app, f1, 20.0)  # ms
    pub = app.runner.run_steps(1)
    assert pub.snapshot.band_us == (20_000, 1_000_000) and pub.settings.stages.band_fixed_by_user
    assert slider.value == pytest.approx((math.log10(20_000), 6.0), abs=0.005)
    assert out1.values == []  # the field that sent 20 ms is never written back
    set_from_page(app, slider, (3.0, 4.5))
    assert (f1.value, f2.value) == (1.0, 31.623)  # 10^3 µs, 10^4.5 µs = 31 623 µs
    before = app.controls.settings
    for field, bad, why in ((f2, 0.5, "τ1 < τ2"), (f1, -5.0, "τ1 < τ2"), (f1, float("nan"), "number of ms")):
        app.notes.clear()
        set_from_page(app, field, bad)
        assert app.notes and why in app.notes[-1][1], (bad, app.notes)
        assert app.controls.settings == before
        assert (f1.value, f2.value) == (1.0, 31.623)  # the field that sent it is put back
    assert app.runner.run_steps(1).snapshot.band_us == (1000, 31_623)


def test_band_follows_tau_b_shows_the_band_in_use_and_turning_it_off_keeps_it(app):
    pub = run_until_band_placed(app)
    in_use = pub.snapshot.band_us
    assert in_use != sm.band_of(app.controls.settings)  # the settings still hold the scenario's band
    assert app.controls.taus.value == sm.log_of_band(in_use)
    assert (app.controls.tau_ms[1].value, app.controls.tau_ms[2].value) == sm.ms_of_band(in_use)
    set_from_page(app, app.controls.band_auto, False)
    pub = app.runner.run_steps(1)
    assert pub.settings.stages.band_fixed_by_user and sm.band_of(pub.settings) == in_use
    assert pub.snapshot.band_us == in_use


def test_defaults_brings_back_the_scenarios_settings(app):
    set_from_page(app, app.controls.handles["lambda"], 3.0)
    set_from_page(app, app.controls.tau_ms[1], 7.0)
    set_from_page(app, app.controls.mode, "classical only")
    click(app, app.controls.force[1])
    changed = app.runner.run_steps(1)
    assert changed.settings.lambda_per_s == 3.0 and changed.snapshot.mode == "classical"
    click(app, app.controls.defaults)
    scenario = load_scenario("sudden-start").settings  # what the scenario itself asks for
    assert app.controls.settings == scenario
    pub = app.runner.run_steps(1)
    assert pub.settings == scenario and not pub.snapshot.stage_forced
    assert app.controls.handles["lambda"].value == scenario.lambda_per_s
    assert app.controls.band_auto.value is not scenario.stages.band_fixed_by_user
    assert app.controls.mode.value.startswith(scenario.mode)


def test_a_band_set_while_paused_reaches_the_panels_without_play(app):
    app.runner.run_steps(700)  # 0.7 s: transitions in the display window
    app.runner.pause()
    paused = app.runner.run_steps(0)
    assert not paused.playing
    assert app.notes == []
    set_from_page(app, app.controls.taus, (3.0, 3.5))  # 1 ms … 3.162 ms: most transitions become slow
    assert app.notes == []
    pub = app.runner.run_steps(0)  # only what the sim thread does between steps while paused
    assert pub.seq > paused.seq and pub.snapshot.step_index == paused.snapshot.step_index
    view = view_of(pub.snapshot, pub.window, pub.settings)
    assert (view.tau1_us, view.tau2_us) == (1000, 3162)
    dt = view.transitions["dt"]
    assert len(dt) > 0
    expected = np.where(dt < 1000, 0, np.where(dt <= 3162, 1, 2))  # paper eq. 1, written out
    assert np.array_equal(view.classes, expected)
    old = view_of(paused.snapshot, paused.window, paused.settings)
    assert not np.array_equal(old.classes, view.classes)  # the panels do change


def test_dragging_one_handle_keeps_the_other_edge_exactly(app):
    pub = run_until_band_placed(app)
    in_use = pub.snapshot.band_us  # e.g. (105 284, 947 555) µs: not on the slider's 0.01 grid
    slider = app.controls.taus
    assert slider.value == sm.log_of_band(in_use)
    lower = round(slider.value[0] - 0.3, 2)
    set_from_page(app, slider, (lower, slider.value[1]))  # τ1 only
    pub = app.runner.run_steps(1)
    assert pub.snapshot.band_us[1] == in_use[1]
    assert pub.snapshot.band_us[0] == round(10**lower)


def test_a_value_that_crossed_an_app_write_is_resent_once_the_control_is_quiet(app):
    run_until_band_placed(app)  # the app wrote the slider (the band in use): a value from the page may cross it
    slider = app.controls.taus
    assert app.controls.writes.count[slider._impl.uuid] >= 1
    out = Outgoing(app, slider)
    for value in ((4.5, 5.9), (4.4, 5.9)):  # the drag goes on: nothing is sent to it
        out.page_value = value
        set_from_page(app, slider, value)
        app.controls.flush_writes()
        assert out.sent == []
    app.controls.flush_writes()  # one GUI update without a new value: the page's last value, once
    assert out.sent == [((4.4, 5.9), (4.4, 5.9))]
    app.controls.flush_writes()
    set_from_page(app, slider, (4.3, 5.9))  # no app write since: nothing to correct
    app.controls.flush_writes()
    app.controls.flush_writes()
    assert len(out.sent) == 1


def test_a_change_of_source_loads_its_own_gain_and_the_slider_shows_it(app):
    """The map picked a gain per source (evservo.loop.gains); choosing a source runs that gain, as
    ``evservo run --source`` does, and a λ moved afterwards is the user's."""
    from evservo.loop.gains import source_gain_per_s

    slider = app.controls.handles["lambda"]
    assert app.controls.settings.source == "avf"
    set_from_page(app, app.controls.source, sm.SOURCE_LABELS["tracker"])
    pub = app.runner.run_steps(1)
    assert pub.settings.source == "tracker"
    assert pub.settings.lambda_per_s == source_gain_per_s("tracker", "two_tone") == slider.value
    set_from_page(app, slider, 20.0)
    assert app.runner.run_steps(1).settings.lambda_per_s == 20.0
    set_from_page(app, app.controls.source, sm.SOURCE_LABELS["avf"])
    pub = app.runner.run_steps(1)
    assert pub.settings.lambda_per_s == source_gain_per_s("avf", "two_tone") == slider.value
