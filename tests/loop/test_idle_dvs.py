"""A DVS nothing needs is not simulated (``ClosedLoop.dvs_when_idle = False``): in mode classical the loop
then skips the DVS's render, sensor and events, and its control is bit for bit the control of the loop
that simulates it (the frame camera's path does not touch the DVS). When the DVS is needed again it
starts afresh, with no burst of stale events."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from evservo.loop import ClosedLoop, builtin

pytestmark = pytest.mark.slow  # closed-loop runs of simulated seconds

STEPS = 900  # 0.9 s: the robot starts at 0.5 s, so the frame camera's servo commands the arm
SWITCH_STEP = 580  # 0.58 s: the robot accelerates, the frame camera's servo lags: the DVS sees motion


def _run(mode: str, dvs_when_idle: bool, steps: int = STEPS):
    sc = builtin("sudden-start").with_overrides(mode=mode, seed=0)
    loop = ClosedLoop(sc, dvs_when_idle=dvs_when_idle)
    try:
        snaps = [loop.step() for _ in range(steps)]
        return snaps, loop.dvs_samples
    finally:
        loop.close()


def _control(snaps):
    return np.array([np.r_[s.q, s.error_px] for s in snaps])


def test_classical_mode_without_the_idle_dvs_commands_the_arm_bit_for_bit_alike():
    on, samples_on = _run("classical", True)
    off, samples_off = _run("classical", False)
    assert np.array_equal(_control(on), _control(off))
    assert np.ptp(_control(on)[:, 0]) > 1e-3, "the arm moved (else the comparison shows nothing)"
    assert samples_off == 0 and samples_on > 0
    assert sum(s.n_events for s in off) == 0 and sum(s.n_events for s in on) > 0


def test_the_flag_changes_nothing_where_a_stage_needs_the_dvs():
    on, _ = _run("events", True, 600)
    off, _ = _run("events", False, 600)
    assert np.array_equal(_control(on), _control(off))
    assert [s.n_events for s in on] == [s.n_events for s in off]


def test_the_dvs_starts_afresh_when_a_stage_needs_it_again():
    """Classical with the DVS off through 0.58 s (the robot accelerating since 0.5 s, the camera behind), then
    events mode: the first packet after the switch has no events, and the next ones carry what a DVS
    that ran all along sees of the same motion (the loop with the DVS on is bit for bit the same arm up
    to the switch), not a burst of everything that changed since it was last sampled."""
    sc = builtin("sudden-start").with_overrides(mode="classical", seed=0)
    off, on = ClosedLoop(sc, dvs_when_idle=False), ClosedLoop(sc)
    try:
        for _ in range(SWITCH_STEP):
            assert off.step().n_events == 0
        running = [on.step().n_events for _ in range(SWITCH_STEP)][-20:]
        assert max(running) > 20, "the DVS sees the motion (else the comparison shows nothing)"
        off.apply(replace(off.settings, mode="events"))
        assert off.step().n_events == 0 and off.dvs_samples == 0
        after = [off.step().n_events for _ in range(3)]
        assert off.dvs_samples > 0
        assert 0 < max(after) <= 2 * max(running), (after, running)
    finally:
        off.close()
        on.close()
