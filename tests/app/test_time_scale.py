"""The time-scale control (issue 19): the runner paces the simulation at the chosen scale × real time, a
scale outside 0.05–1 is refused with its range, and the status line reads the achieved real-time factor
against the chosen scale. The pacing is checked on a fake clock (no wall-clock race): the runner's waits
are recorded instead of slept."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest
from browser_util import FakeLoop, FakeSettings

from evservo_app.logic import runner as runner_module
from evservo_app.logic.runner import TIME_SCALE_RANGE, Published, SimRunner, check_time_scale
from evservo_app.logic.status import behind, rtf_text


class FakeClock:
    """perf_counter that advances only when the runner waits (the steps themselves take no time)."""

    def __init__(self) -> None:
        self.now = 100.0
        self.waits: list[float] = []

    def perf_counter(self) -> float:
        return self.now

    def wait(self, seconds: float) -> bool:
        self.waits.append(seconds)
        self.now += seconds
        return False  # not woken early


@pytest.mark.parametrize("scale", [1.0, 0.5, 0.25, 0.05])
def test_the_runner_paces_the_simulation_at_the_chosen_scale(monkeypatch, scale):
    clock = FakeClock()
    monkeypatch.setattr(runner_module.time, "perf_counter", clock.perf_counter)
    runner = SimRunner(lambda name: FakeLoop(dt_s=0.005), "fake", FakeSettings(), start_playing=True)
    monkeypatch.setattr(runner._wake, "wait", clock.wait)
    runner.set_time_scale(scale)
    runner._drain()
    start_wall, start_sim = clock.now, runner.published.snapshot.sim_time_s
    for _ in range(200):  # what the sim thread does per step while playing
        runner._do_step()
        runner._pace()
    sim_s = runner.published.snapshot.sim_time_s - start_sim
    wall_s = clock.now - start_wall
    assert sim_s == pytest.approx(200 * 0.005)
    # the first step anchors the pace, every later one waits until its sim time / scale has passed
    assert wall_s == pytest.approx((sim_s - 0.005) / scale, rel=1e-9)
    assert runner.published.time_scale == scale


@pytest.mark.parametrize("bad", [0.0, 0.01, 1.5, -1.0, math.nan, math.inf, "abc", None, True])
def test_a_time_scale_outside_its_range_is_refused_with_the_range(bad):
    lo, hi = TIME_SCALE_RANGE
    with pytest.raises(ValueError, match=f"between {lo:g}× and {hi:g}× real time, got"):
        check_time_scale(bad)
    runner = SimRunner(lambda name: FakeLoop(), "fake", FakeSettings(), realtime=False, start_playing=False)
    with pytest.raises(ValueError):
        runner.set_time_scale(bad)
    assert runner.time_scale == 1.0  # nothing changed


def _pub(rtf: float, scale: float) -> Published:
    base = SimRunner(lambda name: FakeLoop(), "fake", FakeSettings(), realtime=False).published
    return replace(base, playing=True, rtf=rtf, capacity=0.3, time_scale=scale)


def test_the_status_reads_the_achieved_pace_against_the_chosen_one():
    assert rtf_text(_pub(0.98, 1.0)) == "0.98×"
    assert "slower than real time" in rtf_text(_pub(0.5, 1.0))
    assert rtf_text(_pub(0.48, 0.5)) == "0.48× of the chosen 0.5×"  # within 10 %: on pace
    slow = rtf_text(_pub(0.3, 0.5))
    assert "slower than the chosen scale" in slow and "its steps alone run at 0.30×" in slow
    # the same rule decides when the GUI thread yields the interpreter (evservo_app.main.GUI_CPU_SHARE)
    assert behind(_pub(0.3, 0.5)) and behind(_pub(0.89, 1.0))
    assert not behind(_pub(0.46, 0.5)) and not behind(_pub(1.2, 1.0))
    assert not behind(replace(_pub(0.1, 1.0), playing=False)) and not behind(replace(_pub(0.1, 1.0), rtf=None))
