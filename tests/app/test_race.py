"""Race mode, the latency budget and the presets, without a browser: the budget against the configs'
own fields, the presets' scenario/source/race/budget/gains, the verdict on synthetic traces, the race
loop's bookkeeping over fake arms, the tracker's sliders, and the app's controls driving all of it."""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, replace

import numpy as np
import pytest
from test_app import click, set_from_page, wait_for

from evservo.loop import LoopSettings, load_scenario
from evservo.pipeline.tracker_config import TrackerConfig
from evservo.runs.run import COMMAND_SPEED_M_S
from evservo.world import frame_camera as fc
from evservo_app.logic import settings_map as sm
from evservo_app.race.budget import (
    BUDGET_SLIDERS,
    LatencyBudget,
    apply_budget,
    budget_markdown,
    frames_delay,
    loop_budgets,
)
from evservo_app.race.loop import FRAMES, RACE_PAIRS, TRACKER, RaceLoop, first_command_s, target_direction, verdict
from evservo_app.race.plan import LoopPlan, build_loop
from evservo_app.race.presets import FRAME_GAIN_PER_S, PRESETS


# ------------------------------------------------------------------ the budget
def test_the_budget_is_read_from_the_configs_own_fields():
    sc = apply_budget(load_scenario("sudden-start"), LatencyBudget(60.0, 4.0, 25.0, 2000.0))
    cam = sc.frame_camera
    assert (cam.frame_rate_hz, cam.exposure_s, cam.delay_s, sc.dvs_rate_hz) == (60.0, 0.004, 0.025, 2000.0)
    b = loop_budgets(sc)
    arm_ms = sc.arm_drive.command_period_s * 1e3
    assert b.packet_ms == pytest.approx(1e3 / sc.dvs_rate_hz)
    assert b.events_total_ms == pytest.approx(1e3 / sc.dvs_rate_hz + sc.sensor.latency_us / 1e3 + arm_ms)
    assert b.frames_min_ms == pytest.approx(cam.exposure_s * 1e3 / 2 + cam.delay_s * 1e3 + arm_ms)
    assert b.frames_max_ms - b.frames_min_ms == pytest.approx(cam.period_s * 1e3)
    assert b.delay_frames == pytest.approx(cam.delay_frames)
    text = budget_markdown(sc, compute_ms=0.5)
    assert f"{b.events_total_ms:.2f} ms" in text and f"{b.frames_min_ms:.1f}–{b.frames_max_ms:.1f} ms" in text


def test_the_default_budget_is_the_models_default_camera():
    sc = load_scenario("sudden-start")
    assert LatencyBudget() == LatencyBudget.of(sc)
    assert apply_budget(sc, LatencyBudget()) == sc
    b = loop_budgets(sc)  # the default delay is exposure/2 + transfer + processing, from the module's figures
    assert b.frame_delay_ms == pytest.approx(1e3 * (fc.EXPOSURE_S / 2 + fc.TRANSFER_S + fc.PROCESSING_S))
    assert frames_delay(3, 30.0) == pytest.approx(100.0)


@pytest.mark.parametrize(
    "kwargs, words",
    [
        (dict(frame_rate_hz=240.0, exposure_ms=10.0), "exposure_s must be in"),
        (dict(exposure_ms=20.0, delay_ms=5.0), "at least half the exposure"),
        (dict(dvs_rate_hz=5.0), "DVS packet rate"),
    ],
)
def test_a_bad_budget_names_the_rule(kwargs, words):
    with pytest.raises(ValueError, match=words):
        LatencyBudget(**kwargs)


def test_a_pending_budget_is_said_to_wait_for_the_reset():
    sc = load_scenario("sudden-start")
    later = apply_budget(sc, LatencyBudget(delay_ms=100.0))
    assert "next Reset" in budget_markdown(sc, None, later)
    assert "next Reset" not in budget_markdown(sc, None, sc)


@pytest.mark.parametrize("spec", BUDGET_SLIDERS, ids=lambda s: s.key)
def test_the_budget_sliders_are_slider_specs_on_its_fields(spec):
    b = LatencyBudget()
    assert isinstance(spec, sm.SliderSpec) and spec.get(b) == getattr(b, spec.path)
    assert spec.min <= spec.get(b) <= spec.max and "next Reset" in spec.hint
    value = spec.clamp(spec.get(b) * 1.05)
    assert spec.get(spec.apply(b, value)) == pytest.approx(value)
    with pytest.raises(ValueError, match=re.escape(spec.label)):
        spec.apply(b, spec.max + spec.step)


def test_set_all_checks_the_budget_once_on_the_final_values():
    by_key = {s.key: s for s in BUDGET_SLIDERS}
    values = {"frame_rate": 240.0, "exposure": 2.0, "delay": 5.0, "dvs_rate": 2000.0}
    with pytest.raises(ValueError):  # the default 10 ms exposure is longer than a frame at 240 Hz
        by_key["frame_rate"].set(LatencyBudget(), 240.0)
    got = sm.set_all(LatencyBudget(), {by_key[k]: v for k, v in values.items()})
    assert got == LatencyBudget(240.0, 2.0, 5.0, 2000.0)
    with pytest.raises(ValueError, match="compute theirs"):
        sm.set_all(LoopSettings(), {sm.SLIDER_BY_KEY["filter_window"]: 2.0})


# ----------------------------------------------------------------- presets
def test_presets_are_named_by_conditions_and_set_scenario_source_race_budget_gains():
    for p in PRESETS:
        assert "first" not in p.name and "win" not in p.name  # conditions, not an expected winner
        assert p.race in RACE_PAIRS
        frames = round(p.budget.delay_ms * p.budget.frame_rate_hz / 1e3)
        assert f"{frames}-frame" in p.name
        assert p.lambda_classical_per_s == FRAME_GAIN_PER_S[frames]
        top = load_scenario(p.scenario).robot_top
        assert top.replace("_", "-") in p.name
        s = p.settings(load_scenario(p.scenario).settings)
        assert (s.source, s.lambda_per_s, s.lambda_classical_per_s) == (
            p.source,
            p.lambda_per_s,
            p.lambda_classical_per_s,
        )


def test_a_preset_builds_the_race_it_names():
    p = PRESETS[0]
    loop = build_loop(p.scenario, p.plan)
    try:
        assert isinstance(loop, RaceLoop)
        assert loop.scenario.frame_camera.delay_s == pytest.approx(p.budget.delay_ms / 1e3)
        assert loop.a.scenario.robot_top == load_scenario(p.scenario).robot_top
        loop.apply(p.settings(loop.settings))
        loop.step()
        sides = RACE_PAIRS[p.race]
        for arm, side in zip((loop.a, loop.b), sides):
            assert (arm.settings.mode, arm.settings.source) == (side.mode, side.source)
            assert arm.settings.lambda_classical_per_s == p.lambda_classical_per_s
        assert loop.a.world is not loop.b.world  # each arm its own world and cameras
    finally:
        loop.close()


def test_the_default_race_runs_each_arm_at_its_own_gain_and_says_so():
    """No preset: the settings are the scenario's (the AVF's 4 /s); the tracker arm runs its own gain
    (evservo.loop.gains), and each arm's text names the gain it runs."""
    from evservo.loop.gains import source_gain_per_s
    from evservo_app.logic.view import view_of
    from evservo_app.race.gui import arm_markdown

    loop = build_loop("sudden-start", LoopPlan(race="event tracker vs frame camera"))
    try:
        loop.step()
        tracker, frames = loop.a.snapshot, loop.b.snapshot
        assert tracker.lambda_per_s == source_gain_per_s("tracker", "two_tone") != loop.settings.lambda_per_s
        assert frames.lambda_classical_per_s == loop.settings.lambda_classical_per_s
        arms = zip((tracker, frames), "AB", loop.sides)
        texts = [arm_markdown(view_of(snap), None, arm, side) for snap, arm, side in arms]
        assert "source tracker, λ 90 /s" in texts[0]
        assert "mode classical, source avf, λ 30 /s" in texts[1]
    finally:
        loop.close()


# ----------------------------------------------------------------- verdict
def test_first_command_toward_the_target_on_a_synthetic_trace():
    t = np.arange(0, 1.0, 0.001)
    u = np.array([0.0, -1.0])  # the target moves along world −y
    toward = np.where(t >= 0.512, 0.05, 0.0)[:, None] * u
    assert first_command_s(t, toward, u, 0.5) == pytest.approx(0.012)
    assert first_command_s(t, np.zeros_like(toward), u, 0.5) is None
    assert first_command_s(t, toward, u, None) is None
    assert first_command_s(t, toward, None, 0.5) is None
    # a command before the onset (a drift at rest) does not count as the response
    early = np.where(((t > 0.1) & (t < 0.2))[:, None], 1.0 * u, toward)
    assert first_command_s(t, early, u, 0.5) == pytest.approx(0.012)
    # nor does a first command the wrong way (the backward start), nor one across the motion
    backward = np.where(((t >= 0.505) & (t < 0.512))[:, None], -u, toward)
    assert first_command_s(t, backward, u, 0.5) == pytest.approx(0.012)
    across = np.where(((t >= 0.505) & (t < 0.512))[:, None], np.array([0.05, 0.0]), toward)
    assert first_command_s(t, across, u, 0.5) == pytest.approx(0.012)


def test_the_target_direction_is_the_paths_own():
    sc = load_scenario("sudden-start")  # heading −90°: along world −y
    onset = sc.target.motion_onset_s
    assert target_direction(sc, 1.0, onset) == pytest.approx([0.0, -1.0], abs=1e-6)
    assert target_direction(sc, 2.0, onset / 2) == pytest.approx([0.0, -1.0], abs=1e-6)
    assert target_direction(sc, 1.0, None) is None


def test_the_verdict_names_the_first_and_by_how_much():
    labels = ("event tracker", "frame camera")
    assert "waiting" in verdict(labels, (None, None), None)
    assert "neither" in verdict(labels, (None, None), 0.02)
    v = verdict(labels, (0.013, 0.139), 0.5)
    assert "A (event tracker) responded first" in v and "126 ms sooner" in v and "139 ms" in v
    v = verdict(labels, (0.2, 0.07), 0.5)
    assert "B (frame camera) responded first" in v and "130 ms sooner" in v
    v = verdict(labels, (None, 0.07), 0.1)
    assert "B (frame camera) responded first" in v and "at least 30 ms later" in v
    assert "tie" in verdict(labels, (0.05, 0.05), 0.1)


@dataclass(frozen=True)
class _Snap:
    sim_time_s: float
    twist_cmd: np.ndarray
    error_px: float
    pipeline_result: object = None
    lost: bool = False
    active_camera: str = "dvs"
    camera_poses: dict = None  # name → T_world_camera; the fake's camera x axis points along ``_DIRECTION``


_DIRECTION = np.array([0.0, -1.0])  # the sudden start's (heading −90°)
_CAMERA_POSE = np.eye(4)
_CAMERA_POSE[:2, :2] = [[_DIRECTION[0], -_DIRECTION[1]], [_DIRECTION[1], _DIRECTION[0]]]  # camera x → _DIRECTION


class _FakeArm:
    """Commands ``speed`` (m/s) from ``t_cmd`` on; one step per ms."""

    def __init__(self, t_cmd: float) -> None:
        self.t_cmd, self.dt_s, self.k = t_cmd, 0.001, 0
        self.settings = LoopSettings()
        self.snapshot = _Snap(0.0, np.zeros(6), 0.0, camera_poses={"dvs": _CAMERA_POSE})

    def apply(self, settings) -> None:
        self.settings = settings

    def step(self):
        self.k += 1
        t = self.k * self.dt_s
        v = 2 * COMMAND_SPEED_M_S if t >= self.t_cmd - 1e-9 else 0.0
        self.snapshot = _Snap(t, np.array([v, 0, 0, 0, 0, 0.0]), 10.0 * t, camera_poses={"dvs": _CAMERA_POSE})
        return self.snapshot

    def reset(self):
        self.k = 0

    def close(self) -> None:
        pass


def test_the_race_loop_records_both_arms_first_commands_every_step():
    sc = load_scenario("sudden-start")
    onset = sc.target.motion_onset_s
    arms = iter([_FakeArm(onset + 0.013), _FakeArm(onset + 0.072)])
    loop = RaceLoop(lambda scenario: next(arms), sc, (TRACKER, FRAMES), sc.settings)
    assert (loop.a.settings.mode, loop.b.settings.mode) == ("events", "classical")
    for _ in range(int(round((onset + 0.05) / 0.001))):
        loop.step()
    race = loop.race
    assert race.first_s[0] == pytest.approx(0.013) and race.first_s[1] is None
    assert "A (event tracker) responded first" in race.verdict
    for _ in range(50):
        loop.step()
    race = loop.race
    assert race.first_s[1] == pytest.approx(0.072)
    assert "59 ms sooner" in race.verdict
    largest = 10.0 * float(loop.a.snapshot.sim_time_s)  # the fake's error grows with t: the last step's
    assert f"A (event tracker) held, largest error {largest:.0f} px" in race.verdict
    assert race.max_errors_px()[0] == pytest.approx(10.0 * race.curve[-1, 0])  # the fake's error grows with t
    t, ea, eb = race.plot_data()
    assert len(t) == len(ea) == len(eb) >= 2 and np.all(np.diff(t) > 0)
    loop.reset()
    assert loop.race.first_s == (None, None) and len(loop.race.curve) == 0


# --------------------------------------------------------- tracker sliders
@pytest.mark.parametrize("spec", sm.TRACKER_SLIDERS, ids=lambda s: s.key)
def test_tracker_sliders_stay_in_the_configs_valid_range(spec):
    s = LoopSettings()
    assert "(" in spec.label and ")" in spec.label or spec.key == "trk_max"  # a unit in the label
    assert spec.get(s) == pytest.approx(spec.get(replace(s, pipeline=replace(s.pipeline, tracker=TrackerConfig()))))
    for v in (spec.min, spec.max):
        new = spec.apply(s, v)  # builds a valid TrackerConfig (its own checks run)
        assert isinstance(new.pipeline.tracker, TrackerConfig)
        assert spec.get(new) == pytest.approx(v, rel=1e-3, abs=1e-3)
    with pytest.raises(ValueError, match="must be between"):
        spec.apply(s, spec.max + 1)
    assert math.isfinite(spec.get(s)) and spec.min <= spec.get(s) <= spec.max  # the default is in range


# --------------------------------------------------------- the app's controls
@pytest.fixture(scope="module")
def app():
    from evservo_app.main import default_app

    a = default_app(port=0)
    a.notes = []
    a.notifier = lambda client, title, body, **kw: a.notes.append((title, body))
    yield a
    a.runner._loop.close()
    a.server.stop()


@pytest.mark.slow
def test_the_source_dropdown_and_a_tracker_slider_reach_the_core(app):
    set_from_page(app, app.controls.source, sm.SOURCE_LABELS["tracker"])
    set_from_page(app, app.controls.handles["trk_threshold"], 20.0)
    pub = app.runner.run_steps(2)
    assert pub.settings.source == "tracker"
    assert pub.snapshot.pipeline_config.tracker.support_threshold == 20.0
    assert pub.snapshot.pipeline_result.tracker is not None  # the tracker runs, its clusters reach the view
    app.update_once(pub)


@pytest.mark.slow
def test_a_bad_budget_from_the_page_notifies_and_keeps_the_old_one(app):
    before = app.plan
    app.notes.clear()
    set_from_page(app, app.race.sliders["exposure"], 60.0)  # longer than a frame at 30 fps
    wait_for(lambda: app.notes, what="the notification")
    assert "Latency budget not accepted" in app.notes[-1][0] and "one frame period" in app.notes[-1][1]
    assert app.plan == before
    assert app.race.sliders["exposure"].value == pytest.approx(fc.EXPOSURE_S * 1e3)


@pytest.mark.slow
def test_a_budget_takes_effect_at_the_next_reset(app):
    set_from_page(app, app.race.sliders["delay"], 100.0)
    pub = app.runner.run_steps(1)
    assert pub.scenario_obj.frame_camera.delay_s == pytest.approx(fc.DEFAULT_DELAY_S)  # not yet
    app.race.update(pub, None, False)
    app.race._budget_text(pub)
    assert "next Reset" in app.race.budget_text.content
    app.runner.reset()
    pub = app.runner.run_steps(1)
    assert pub.scenario_obj.frame_camera.delay_s == pytest.approx(0.1)
    assert pub.settings.source == "tracker"  # the user's settings survive the rebuild


@pytest.mark.slow
def test_race_mode_from_the_controls_then_a_preset_then_off(app):
    set_from_page(app, app.race.pair, "AVF vs event tracker")
    set_from_page(app, app.race.race_on, True)
    pub = app.runner.run_steps(2)
    assert pub.race is not None and pub.race.labels == ("AVF (paper)", "event tracker")
    app.update_once(pub)
    assert all(c.visible for c in app.race.columns.values())
    assert app.race.images["A"].image.shape[1] == 384
    p = PRESETS[2]
    set_from_page(app, app.race.preset, p.name)
    click(app, app.race.load_preset)
    pub = app.runner.run_steps(2)
    app.update_once(pub)
    assert pub.scenario == p.scenario and pub.race.labels == tuple(s.label for s in RACE_PAIRS[p.race])
    assert pub.scenario_obj.frame_camera.delay_s == pytest.approx(p.budget.delay_ms / 1e3)
    assert app.controls.scenario.value == p.scenario and app.race.race_on.value
    assert app.controls.handles["lambda_classical"].value == p.lambda_classical_per_s
    set_from_page(app, app.race.race_on, False)
    pub = app.runner.run_steps(1)
    app.update_once(pub)
    assert pub.race is None and not any(c.visible for c in app.race.columns.values())
    assert pub.scenario == p.scenario and pub.settings.lambda_classical_per_s == p.lambda_classical_per_s
    assert LoopPlan(budget=p.budget) == app.plan


def test_the_verdict_says_who_held_as_well_as_who_responded_first():
    """Issue 21: 'A responded first' while A's error grew to 10× B's. Responding first is not holding."""
    labels = ("event tracker", "frame camera")
    v = verdict(labels, (0.013, 0.139), 0.5, ((80.4, True), (8.2, False)))
    first, held = v.split("  \n")
    assert "A (event tracker) responded first" in first
    assert held == "A (event tracker) **lost it**, largest error 80 px; B (frame camera) held, largest error 8 px"
    assert verdict(labels, (None, None), None, ((None, False), (None, False))) == verdict(labels, (None, None), None)
    assert "largest error –" in verdict(labels, (None, None), 0.01, ((None, False), (2.0, False)))
