"""The timeline without a browser (issue 21, item 3): it keeps exactly the last 10 s of published steps and
evicts the oldest; the state at the cursor is the snapshot of that step; the markers fall at the sim times a
headless run of the same scenario reports (the loop is deterministic for a seed); steps of 1 and 10 ms; a
recording seeks exactly and plays above real time within its range; bad input names the range."""

from __future__ import annotations

import sys
from dataclasses import fields, replace
from pathlib import Path

import numpy as np
import pytest
from browser_util import FakeLoop, FakeSettings

from evservo.events import DVS128, EVENT_DTYPE
from evservo.loop import LoopSettings, load_scenario
from evservo.runs.run import run_scenario
from evservo_app.logic.markers import FIRST_COMMAND, ONSET, STAGE_SWITCH, render_strip
from evservo_app.logic.replay_source import Recording, ReplayLoop
from evservo_app.logic.runner import REPLAY_TIME_SCALE_RANGE, TIME_SCALE_RANGE, SimRunner
from evservo_app.logic.scenarios import default_settings
from evservo_app.logic.timeline import COMPACT_CLUSTER_DTYPE, SPAN_S, Cursor, Timeline, compact_result, copy_with
from evservo_app.logic.view import view_of
from evservo_app.race.plan import LoopPlan, make_loop_factory

SCENARIO = "sudden-start"
RUN_S = 1.0
"""Long enough for the sudden start's onset (0.5 s), first command and stage switch (0.839 s)."""


def fake_runner(dt_s: float = 0.001) -> tuple[SimRunner, Timeline]:
    runner = SimRunner(lambda name: FakeLoop(dt_s=dt_s), "fake", FakeSettings(), realtime=False, start_playing=False)
    timeline = Timeline()
    runner.add_listener(timeline.add)
    return runner, timeline


def real_runner(plan: LoopPlan | None = None):
    """A runner over the app's own loop factory, a timeline on it, and every record as published."""
    plan = plan or LoopPlan()
    runner = SimRunner(make_loop_factory(lambda: plan), SCENARIO, default_settings(SCENARIO), realtime=False)
    timeline, published = Timeline(), []
    runner.add_listener(timeline.add)
    runner.add_listener(published.append)
    return runner, timeline, published


@pytest.fixture(scope="module")
def single():
    runner, timeline, published = real_runner()
    runner.run_steps(round(RUN_S / runner.dt_s))
    return runner, timeline, published


# ------------------------------------------------------------------ the ring
def test_the_ring_keeps_exactly_the_last_10_s_and_evicts_the_oldest():
    runner, timeline = fake_runner(0.001)
    runner.run_steps(10_500)
    newest = runner.published.snapshot.sim_time_s
    lo, hi = timeline.span
    assert len(timeline) == 10_000 == round(SPAN_S / 0.001)  # one entry per 1 ms step, 10 s of them
    assert hi == newest and hi - lo == pytest.approx(SPAN_S - 0.001, abs=1e-9)
    assert timeline.times()[0] > newest - SPAN_S  # the step 10 s before the newest is gone ...
    runner.run_steps(1)
    assert timeline.span[0] == pytest.approx(lo + 0.001, abs=1e-9) and len(timeline) == 10_000  # ... one in, one out


def test_a_reset_or_a_new_loop_starts_the_timeline_afresh():
    runner, timeline = fake_runner()
    runner.run_steps(50)
    runner.reset()
    runner.run_steps(3)
    assert timeline.span == pytest.approx((0.0, 0.003)) and len(timeline) == 4
    runner.rebuild()
    runner.run_steps(2)
    assert timeline.span == pytest.approx((0.0, 0.002)) and timeline.cleared >= 2


def test_a_command_while_paused_replaces_the_step_instead_of_adding_one():
    runner, timeline = fake_runner()
    runner.run_steps(5)
    runner.request_settings(replace(FakeSettings(), lambda_per_s=0.7))
    runner.run_steps(0)
    assert len(timeline) == 5 and timeline.at(0.005).settings.lambda_per_s == 0.7


# --------------------------------------------------------------- the cursor
def test_steps_of_1_and_10_ms_and_past_the_newest_step_is_live():
    runner, timeline = fake_runner(0.001)
    runner.run_steps(100)
    cursor = Cursor(timeline)
    assert cursor.step(-0.010) == pytest.approx(0.090) and not cursor.live
    assert cursor.step(-0.001) == pytest.approx(0.089)
    assert cursor.step(+0.001) == pytest.approx(0.090)
    assert cursor.step(+0.010) == pytest.approx(0.100)
    assert cursor.step(+0.001) is None and cursor.live  # past the newest: live again
    cursor.seek(0.0055)
    assert cursor.t_s == pytest.approx(0.005)  # the step at or before
    coarse_runner, coarse = fake_runner(0.005)  # 5 ms steps (a replay's): a 1 ms step still moves one step
    coarse_runner.run_steps(10)
    c = Cursor(coarse)
    c.seek(0.025)
    assert c.step(+0.001) == pytest.approx(0.030) and c.step(-0.001) == pytest.approx(0.025)


@pytest.mark.parametrize("bad", [-1.0, 0.2, float("nan"), "abc", None, True])
def test_a_cursor_outside_the_kept_span_is_refused_naming_it(bad):
    runner, timeline = fake_runner()
    runner.run_steps(100)
    cursor = Cursor(timeline)
    with pytest.raises(ValueError, match=r"the timeline holds sim time 0\.0010 s to 0\.1000 s; got"):
        cursor.seek(bad)
    assert cursor.live


def _views_equal(a, b) -> None:
    for f in fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
            same = x is None or np.array_equal(x, y, equal_nan=x.dtype.kind == "f")
            assert (x is None) == (y is None) and same, f.name
        elif f.name == "robot_poses":
            assert all(np.array_equal(p, q) for p, q in zip(x, y)) and len(x) == len(y)
        elif f.name == "camera_poses":
            assert x.keys() == y.keys() and all(np.array_equal(x[k], y[k]) for k in x)
        else:
            assert x == y or (x != x and y != y), f.name


def test_the_state_at_the_cursor_is_the_snapshot_of_that_step(single):
    runner, timeline, published = single
    by_time = {round(p.snapshot.sim_time_s, 6): p for p in published}
    cursor = Cursor(timeline)
    latest = runner.published
    for t in (0.25, 0.5, 0.839, 0.84, 0.95):
        cursor.seek(t)
        shown = cursor.shown(latest)
        want = by_time[round(t, 6)]
        assert shown.snapshot.sim_time_s == want.snapshot.sim_time_s and shown.seq == want.seq
        got = view_of(shown.snapshot, shown.window, shown.settings)
        _views_equal(got, view_of(want.snapshot, want.window, want.settings))
        assert shown.playing == latest.playing and shown.steps == latest.steps  # the runner's own state
    # what the panels draw differs from one step to the next: the event images do
    cursor.seek(0.839)
    a = view_of(cursor.shown(latest).snapshot, cursor.shown(latest).window)
    cursor.step(-0.001)
    b = view_of(cursor.shown(latest).snapshot, cursor.shown(latest).window)
    assert a.sim_time_s - b.sim_time_s == pytest.approx(0.001) and not np.array_equal(a.events, b.events)
    cursor.go_live()
    assert cursor.shown(latest) is latest


def test_a_kept_step_costs_a_few_kilobytes(single):
    """The figure behind the memory bound: each kept step's own bytes, measured by walking its objects."""
    _, timeline, _ = single
    entries = list(timeline._entries)
    per_step = _deep_bytes(entries) / len(entries)
    assert per_step < 9_000, f"{per_step:.0f} B a kept step"
    assert timeline.bytes_kept / len(entries) == pytest.approx(per_step, rel=0.3)  # the estimate shown in the GUI
    kept = entries[-1].snapshot.pipeline_result.clusters
    assert kept.dtype == COMPACT_CLUSTER_DTYPE


def _deep_bytes(objs) -> int:
    seen, total, stack = set(), 0, list(objs)
    while stack:
        o = stack.pop()
        if id(o) in seen or isinstance(o, type):
            continue
        seen.add(id(o))
        total += sys.getsizeof(o) if not isinstance(o, np.ndarray) or o.base is None else 112
        if isinstance(o, np.ndarray):
            if o.base is not None:
                stack.append(o.base)
        elif isinstance(o, dict):
            stack.extend(o.values())
        elif isinstance(o, (list, tuple, set, frozenset)):
            stack.extend(o)
        elif hasattr(o, "__dataclass_fields__"):
            stack.extend(getattr(o, f) for f in o.__dataclass_fields__ if f not in ("settings", "scenario_obj"))
    return total


# -------------------------------------------------------------- the markers
def test_the_markers_fall_where_the_headless_run_of_the_same_scenario_says(single):
    _, timeline, _ = single
    summary = run_scenario(load_scenario(SCENARIO), duration_s=RUN_S).summary
    onset = summary["motion_onset_s"]
    marks = timeline.markers()
    by_kind = {k: [m.t_s for m in marks if m.kind == k] for k in (ONSET, FIRST_COMMAND, STAGE_SWITCH)}
    assert by_kind[ONSET] == [onset]
    assert summary["first_toward_command_s"] is not None
    assert by_kind[FIRST_COMMAND] == [pytest.approx(onset + summary["first_toward_command_s"], abs=1e-9)]
    assert by_kind[STAGE_SWITCH] == pytest.approx(summary["stage_switch_times_s"], abs=1e-9)
    assert [m.label for m in marks if m.kind == STAGE_SWITCH] == [
        f"stage {s['from']} → {s['to']}" for s in summary["stage_switches"]
    ]
    strip = render_strip(timeline.span, marks, 0.5)
    assert strip.shape[2] == 3 and (strip == (220, 30, 30)).all(axis=2).any()  # the onset's red tick is drawn


@pytest.mark.slow
def test_a_race_keeps_both_arms_and_marks_each_arms_first_command_and_switches():
    runner, timeline, published = real_runner(LoopPlan(race="event tracker vs frame camera"))
    runner.run_steps(650)
    race = runner.published.race
    marks = timeline.markers()
    assert [m.t_s for m in marks if m.kind == ONSET] == [race.onset_s]
    for i, arm in enumerate("AB"):
        first = [m.t_s for m in marks if m.kind == FIRST_COMMAND and m.arm == arm]
        assert race.first_s[i] is not None and first == [pytest.approx(race.onset_s + race.first_s[i])]
        stages = [(p.snapshot if arm == "A" else p.race.b_snapshot).stage for p in published]
        times = [p.snapshot.sim_time_s for p in published]
        switches = [t for t, s0, s1 in zip(times[1:], stages, stages[1:]) if s1 != s0]
        assert [m.t_s for m in marks if m.kind == STAGE_SWITCH and m.arm == arm] == switches
    cursor = Cursor(timeline)
    cursor.seek(race.onset_s)
    shown = cursor.shown(runner.published)
    want = next(p for p in published if p.snapshot.sim_time_s == shown.snapshot.sim_time_s)
    assert shown.race.b_snapshot.sim_time_s == want.race.b_snapshot.sim_time_s
    assert np.array_equal(shown.race.b_snapshot.q, want.race.b_snapshot.q) and shown.race.verdict == want.race.verdict
    assert len(shown.race.curve) == len(want.race.curve)  # the race plot up to the cursor


# -------------------------------------------------------------- recordings
def _square(n_packets: int = 80, packet_us: int = 5000) -> np.ndarray:
    rows = [
        (1_000_000 + k * packet_us + j * 100, 20 + k % 90 + j % 6, 50 + j // 6, (j + k) % 2)
        for k in range(n_packets)
        for j in range(36)
    ]
    ev = np.zeros(len(rows), EVENT_DTYPE)
    ev["t"], ev["x"], ev["y"], ev["p"] = zip(*rows)
    return ev


def _replay(ev) -> ReplayLoop:
    return ReplayLoop(Recording("square", Path("square.npz"), "npz", DVS128, ev), LoopSettings(), None)


def test_a_seek_in_a_recording_lands_where_a_continuous_replay_is():
    ev = _square()
    straight = _replay(ev)
    at = {}
    for _ in range(60):
        snap = straight.step()
        at[round(snap.sim_time_s, 6)] = snap
    seeking = _replay(ev)
    for t in (0.2, 0.1, 0.2975, 0.05):  # forward, back, between packets (→ the one before), back
        snap = seeking.seek(t)
        want = at[round(np.floor(t / 0.005 + 1e-9) * 0.005, 6)]
        assert snap.sim_time_s == pytest.approx(want.sim_time_s)
        for name in ("events", "transitions", "clusters", "histogram_counts"):
            assert np.array_equal(getattr(snap.pipeline_result, name), getattr(want.pipeline_result, name)), name
    assert seeking.seek(0).sim_time_s == 0.0


@pytest.mark.parametrize("bad", [-0.1, 0.5, float("nan"), "x", None])
def test_a_seek_outside_the_recording_names_its_range(bad):
    loop = _replay(_square())
    loop.step()
    with pytest.raises(ValueError, match=r"a seek in square goes to between 0 and 0\.400 s of the recording; got"):
        loop.seek(bad)
    assert loop.snapshot.sim_time_s == pytest.approx(0.005)  # nothing changed


def test_a_recording_plays_above_real_time_within_its_range_and_the_simulation_does_not():
    runner = SimRunner(lambda name: FakeLoop(), "fake", FakeSettings(), realtime=False, start_playing=False)
    with pytest.raises(ValueError, match=f"between {TIME_SCALE_RANGE[0]:g}× and {TIME_SCALE_RANGE[1]:g}×"):
        runner.set_time_scale(2.0)
    runner.start_replay(lambda idle, settings: _replay(_square()))
    runner.run_steps(1)
    lo, hi = REPLAY_TIME_SCALE_RANGE
    assert runner.time_scale_range == (lo, hi)
    runner.set_time_scale(2.5)
    assert runner.run_steps(1).time_scale == 2.5
    with pytest.raises(ValueError, match=f"between {lo:g}× and {hi:g}× real time, got 5"):
        runner.set_time_scale(5)
    runner.stop_replay()
    assert runner.run_steps(1).time_scale == 1.0  # back to the simulation: real time at most


def test_a_cursor_goes_live_when_the_timeline_starts_afresh():
    runner, timeline = fake_runner()
    runner.run_steps(100)
    cursor = Cursor(timeline)
    cursor.seek(0.05)
    runner.reset()
    runner.run_steps(80)
    assert cursor.shown(runner.published) is runner.published and cursor.live  # 0.05 s is of the old run


# -------------------------------------------------------------- the records' copies
def _same_fields(a, b) -> bool:
    return type(a) is type(b) and all(getattr(a, f.name) is getattr(b, f.name) for f in fields(a))


def test_copy_with_gives_what_dataclasses_replace_gives(single):
    """The timeline's cheap copy of a record against the standard library's: the same type, every field the
    same object, the record itself untouched; a field the record lacks is refused as replace refuses it."""
    _, _, published = single
    pub = published[-1]
    snap, result = pub.snapshot, pub.snapshot.pipeline_result
    small = compact_result(result)
    for obj, changes in (
        (result, {"clusters": small.clusters}),
        (snap, {"pipeline_result": small}),
        (pub, {"snapshot": snap, "window": (small,), "race": None}),
    ):
        before = {f.name: getattr(obj, f.name) for f in fields(obj)}
        assert _same_fields(copy_with(obj, **changes), replace(obj, **changes))
        assert {f.name: getattr(obj, f.name) for f in fields(obj)} == before
    with pytest.raises(TypeError, match="no_such_field"):
        copy_with(snap, no_such_field=1)


def test_copy_with_leaves_a_cached_property_behind_and_runs_post_init_where_there_is_one():
    from dataclasses import dataclass
    from functools import cached_property

    @dataclass(frozen=True)
    class Cached:
        x: int

        @cached_property
        def doubled(self) -> int:
            return 2 * self.x

    a = Cached(1)
    assert a.doubled == 2 and copy_with(a, x=5).doubled == 10  # not the copied 2

    @dataclass(frozen=True)
    class Checked:
        x: int

        def __post_init__(self):
            if self.x < 0:
                raise ValueError("x must be >= 0")

    with pytest.raises(ValueError, match="x must be >= 0"):
        copy_with(Checked(1), x=-1)  # through replace, so through __post_init__
