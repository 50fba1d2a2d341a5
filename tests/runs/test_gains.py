"""The gain picking (evservo/runs/gains.py): both stability rules on hand-made summaries whose answer is
known by construction, and the max and RMS error reported beside the pick."""

from __future__ import annotations

import math

import pytest

from evservo.runs.gains import highest_stable, pick, stable


def _row(gain, seed, *, lost=False, oscillating=False, reversals=0, max_px=5.0, rms_px=2.0):
    return {
        "gain_per_s": gain,
        "seed": seed,
        "lost": lost,
        "oscillating": oscillating,
        "camera_reversals": reversals,
        "max_error_px": max_px,
        "rms_error_px": rms_px,
    }


# noisy but not oscillating at every gain up to 30; oscillating from 60; many reversals from 8
ROWS = [
    _row(g, s, oscillating=g >= 60, reversals=0 if g < 8 else 20, max_px=40 / g + s, rms_px=10 / g + s)
    for g in (2.0, 4.0, 8.0, 16.0, 30.0, 60.0)
    for s in (0, 1)
]


def test_the_rules_differ_only_in_what_they_count():
    assert highest_stable(ROWS, "gain_per_s") == 30.0
    assert highest_stable(ROWS, "gain_per_s", rule="oscillation") == 30.0
    assert highest_stable(ROWS, "gain_per_s", rule="reversals") == 4.0


def test_a_lost_run_is_unstable_under_either_rule():
    r = _row(4.0, 0, lost=True)
    assert not stable(r, rule="oscillation")
    assert not stable(r, rule="reversals")


def test_one_oscillating_seed_makes_the_gain_unstable():
    rows = ROWS + [_row(16.0, 2, oscillating=True)]
    assert highest_stable(rows, "gain_per_s") == 8.0


def test_pick_reports_the_picked_gains_max_and_rms_error_over_its_seeds():
    p = pick(ROWS, "gain_per_s")
    assert p["gain"] == 30.0 and p["runs"] == 2 and p["rule"] == "oscillation"
    assert p["max_error_px"] == pytest.approx(40 / 30 + 1)
    assert p["rms_error_px"] == pytest.approx(math.sqrt(((10 / 30) ** 2 + (10 / 30 + 1) ** 2) / 2))


def test_no_stable_gain_gives_none_and_no_errors():
    rows = [_row(g, 0, oscillating=True) for g in (2.0, 4.0)]
    assert pick(rows, "gain_per_s") == {
        "gain": None,
        "rule": "oscillation",
        "max_error_px": None,
        "rms_error_px": None,
        "runs": 0,
    }


def test_an_unknown_rule_and_a_summary_without_the_verdict_are_clear_errors():
    with pytest.raises(ValueError, match="oscillation, reversals"):
        stable(ROWS[0], rule="wobble")
    old = {k: v for k, v in ROWS[0].items() if k != "oscillating"}
    with pytest.raises(KeyError, match="rule='reversals'"):
        stable(old)
    assert stable(old, rule="reversals")


def test_an_unjudged_run_is_refused_not_called_stable():
    with pytest.raises(ValueError, match="not judged"):
        stable(_row(4.0, 0, oscillating=None))
