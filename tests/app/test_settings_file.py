"""Settings you can keep (issue 21, item 2), without a browser: a settings TOML exported from the app
reproduces the same run headless, and a bad file is one clear notification that changes nothing.

The reference for "the same run" is the core's own headless runner (:func:`evservo.runs.run.run_scenario`)
over the exported file read back by the core's loader: the app's runner, stepped in this thread, must give
the same trace step for step (the closed loop is deterministic for a seed: the sensor's noise is its only
randomness and it is seeded; pybullet steps the same inputs to the same state).
"""

from __future__ import annotations

import numpy as np
import pytest
import tomllib

from evservo.loop.scenario_toml import scenario_from_text
from evservo.runs.run import TraceRecorder, run_scenario
from evservo_app.logic import settings_file as sf
from evservo_app.logic import settings_map as sm
from evservo_app.logic.runner import SimRunner
from evservo_app.logic.scenarios import default_settings
from evservo_app.main import default_app
from evservo_app.race.plan import make_loop_factory

pytestmark = pytest.mark.timeout(600)

DURATION_S = 1.2
"""Simulated seconds compared: past the sudden start's onset (0.5 s) and its switch to stage 2 (~0.84 s)."""
CHANGES = {"lambda": 3.5, "eps": 60, "r": 20.0, "window": 60, "filter_window": 3.0, "speed": 1.2}
"""Slider values as the page shows them (ms for ε and the windows, px, 1/s, ×)."""
BAND_MS = (30.0, 900.0)
"""τ1, τ2 as the page's fields show them (ms)."""


def _changed_settings(settings):
    for key, value in CHANGES.items():
        settings = sm.SLIDER_BY_KEY[key].apply(settings, value)
    return sm.set_band(settings, tuple(1000 * t for t in BAND_MS))


def _trace_of(snapshots) -> dict:
    rec = TraceRecorder()
    for snap in snapshots:
        rec.add(snap)
    return rec.trace()


@pytest.mark.slow
def test_an_exported_file_reproduces_the_apps_run_headless():
    book = sf.ScenarioBook()
    runner = SimRunner(
        make_loop_factory(scenario_of=book.scenario),
        "sudden-start",
        default_settings("sudden-start"),
        realtime=False,
    )
    settings = _changed_settings(runner.published.settings)
    runner.request_settings(settings)
    runner.reset()  # the app's run under these settings from t = 0
    runner.run_steps(0)
    snaps = []
    n = int(round(DURATION_S / runner.dt_s))
    for _ in range(n):
        snaps.append(runner.run_steps(1).snapshot)
    app_trace = _trace_of(snaps)

    pub = runner.published
    name, text = sf.export_text(pub.scenario_obj, settings)
    assert name == "sudden-start-settings.toml"
    data = tomllib.loads(text)["scenario"]
    # one unit per quantity: the page's ms are the file's µs, as on the command line
    assert data["pipeline"]["classify"] == {"tau1_us": 30_000, "tau2_us": 900_000}
    assert data["pipeline"]["cluster"]["eps_us"] == 60_000 and data["pipeline"]["feature"]["window_us"] == 60_000
    assert data["pipeline"]["filter"]["correlation_time_us"] == 3_000
    assert (data["lambda_per_s"], data["robot_speed_scale"], data["pipeline"]["cluster"]["r_px"]) == (3.5, 1.2, 20.0)
    assert data["stages"]["band_fixed_by_user"] is True  # the user's band, as the page's fields set it

    headless = run_scenario(scenario_from_text(text, name), duration_s=n * runner.dt_s).trace
    assert len(headless["time_s"]) == len(app_trace["time_s"]) == n
    assert set(headless["stage"].tolist()) >= {1, 2}  # the run got somewhere worth comparing
    for key in ("time_s", "stage", "q", "object_pose", "n_events", "class_counts", "s_px", "tau1_us", "tau2_us"):
        np.testing.assert_array_equal(app_trace[key], headless[key], err_msg=key)


# ------------------------------------------------------------- loading, in the app
@pytest.fixture(scope="module")
def app():
    """The real app (sudden start), its threads not started; notifications collected."""
    a = default_app(port=0)
    a.notes = []
    a.notifier = lambda client, title, body, **kw: a.notes.append((title, body))
    yield a
    a.server.stop()


BAD = {
    "broken.toml": (b"[scenario\nname = 1\n", "line 1"),
    "wrong_key.toml": (b'[scenario]\nextends = "sudden-start"\nlambdaa_per_s = 3\n', "scenario.lambdaa_per_s"),
    "wrong_part.toml": (b'[scenario]\nextends = "sudden-start"\n[scenario.pipeline.clusters]\n', "pipeline.clusters"),
    "bad_value.toml": (b'[scenario]\nextends = "sudden-start"\nlambda_per_s = -2\n', "lambda_per_s must be > 0"),
    "bad_type.toml": (b'[scenario]\nextends = "sudden-start"\nseed = "seven"\n', "seed must be an integer"),
    "crossed_band.toml": (
        b'[scenario]\nextends = "sudden-start"\n[scenario.pipeline.classify]\ntau1_us = 9000\ntau2_us = 10\n',
        "tau1_us < tau2_us",
    ),
    "latin1.toml": ('[scenario]\nname = "café"\n'.encode("latin-1"), "not UTF-8"),
    "empty.toml": (b"  \n", "is empty"),
    "notes.txt": (b"[scenario]\n", "not a settings file"),
    "huge.toml": (b"# " + b"x" * (2 << 20), "larger than a settings file"),
}


@pytest.mark.parametrize("name", sorted(BAD))
def test_a_bad_file_is_one_clear_line_and_changes_nothing(app, name):
    content, words = BAD[name]
    before = (app.controls.settings, app.runner.published.settings, app.runner.published.generation)
    app.notes.clear()
    app.settings_file.load(None, name, content)
    app.runner.run_steps(1)
    assert len(app.notes) == 1
    title, body = app.notes[0]
    assert title == "Settings file not loaded" and words in body and name in body, body
    assert "\n" not in body and "Traceback" not in body
    assert (app.controls.settings, app.runner.published.settings, app.runner.published.generation) == before


def test_an_exported_file_of_this_scenario_loads_into_the_controls_and_the_run_goes_on(app):
    changed = _changed_settings(app.controls.settings)
    _, text = sf.export_text(app.runner.published.scenario_obj, changed)
    generation = app.runner.published.generation
    app.settings_file.load(None, "mine.toml", text.encode())
    app.runner.run_steps(1)
    assert app.controls.settings == changed and app.runner.published.settings == changed
    assert app.runner.published.generation == generation  # the same loop: not restarted
    for key, value in CHANGES.items():
        assert sm.SLIDER_BY_KEY[key].get(app.controls.settings) == pytest.approx(value), key


def test_a_file_of_another_scenario_joins_the_dropdown_and_starts_it(app):
    from dataclasses import replace

    from evservo.loop import builtin
    from evservo.loop.scenario_dump import scenario_to_toml

    other = builtin("line").with_settings(lambda_per_s=4.0)
    other = replace(other, name="my-line", duration_s=2.0)
    app.settings_file.load(None, "my-line.toml", scenario_to_toml(other).encode())
    pub = app.runner.run_steps(1)
    assert pub.scenario == "my-line" and pub.scenario_obj == other
    assert "my-line" in app.controls.scenario.options
    app.update_once(pub)  # the GUI thread adopts the new loop's settings
    assert app.controls.settings == other.settings and app.controls.scenario.value == "my-line"
    assert app.book.settings("my-line") == other.settings  # what Defaults restores
    app.settings_file.load(None, "again.toml", scenario_to_toml(builtin("sudden-start")).encode())
    app.runner.run_steps(1)
    app.update_once()
    assert app.runner.published.scenario == "sudden-start"  # a built-in's own file is that built-in's world


def test_a_server_file_comes_from_the_data_folder_only(app, tmp_path):
    from evservo_app.logic.data_folder import DataFolder

    sc = app.runner.published.scenario_obj
    (tmp_path / "kept.toml").write_text(sf.export_text(sc, _changed_settings(sc.settings))[1])
    app.replay.set_data_folder(DataFolder.at(tmp_path))
    for outside in ("/etc/passwd", "../kept.toml", str(tmp_path.parent / "x.toml")):
        app.settings_file.path.value = outside
        with pytest.raises(ValueError, match="is not a recording in the app's data folder"):  # its one refusal
            app.settings_file._on_path(None)  # (the button's guard turns it into a notification)
    app.settings_file.path.value = "kept.toml"
    app.settings_file._on_path(None)
    app.runner.run_steps(1)
    assert sm.SLIDER_BY_KEY["lambda"].get(app.runner.published.settings) == CHANGES["lambda"]
