"""The snapshot's age at the browser (evservo_app.measure.snapshot_age_s) on histories worked out by hand."""

from __future__ import annotations

import pytest

from evservo_app.measure import snapshot_age_s

# the simulation at half real time: sim s = 0.5 × wall s, read every 10 ms of wall time, from wall 100 s
STEADY = [(100.0 + 0.01 * k, 0.005 * k) for k in range(201)]


def test_the_age_is_the_wall_time_since_the_simulation_reached_the_shown_time():
    # sim 0.4 s was reached at wall 100.8 s; read at wall 101.5 s it is 0.7 s old
    assert snapshot_age_s(STEADY, 0.4, 101.5) == pytest.approx(0.7)
    # between two readings: sim 0.4025 s at wall 100.805 s (interpolated)
    assert snapshot_age_s(STEADY, 0.4025, 101.0) == pytest.approx(0.195)


def test_after_a_restart_the_newest_crossing_counts():
    # the scenario restarts at wall 102 s (sim back to 0) and runs on at half real time
    restarted = STEADY + [(102.0 + 0.01 * k, 0.005 * k) for k in range(1, 101)]
    # sim 0.3 s: reached in the second cycle at wall 102.6 s, not the first's 100.6 s
    assert snapshot_age_s(restarted, 0.3, 103.0) == pytest.approx(0.4)
    # sim 0.9 s: not reached yet in the second cycle, so the page still shows the first (wall 101.8 s)
    assert snapshot_age_s(restarted, 0.9, 103.0) == pytest.approx(1.2)


def test_a_state_shown_the_moment_it_is_made_is_not_older_than_zero_and_an_unreached_one_has_no_age():
    # the readings around wall 100.505 s straddle it: the crossing at 100.5075 s is after it, so age 0
    assert snapshot_age_s(STEADY, 0.25375, 100.505) == 0.0
    assert snapshot_age_s(STEADY, 5.0, 103.0) is None  # never reached
    assert snapshot_age_s(STEADY, 0.4, 100.5) is None  # reached only after the reading
