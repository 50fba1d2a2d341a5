"""The map's hybrids and its bounds (issue 18, items 5 and 6), against the scenario's own definition.

- Every hybrid is mode ``auto`` with its event source as stage 2 and runs the picked gains of the two
  configurations it names, both of which are swept.
- Over what "held" holds: the target's travel and its time at full speed within a run, against the
  kinematics of the sudden start worked out by hand (accelerate at a to v, cruise 0.45 m, stop at a).
"""

from __future__ import annotations

import pytest

from evservo.reproduce.crossover import HYBRIDS, configs, scenario, swept
from evservo.reproduce.crossover_report import target_span
from evservo.reproduce.params import FULL, QUICK

CRUISE_M = 0.45  # the sudden start's cruise (evservo/loop/builtin_scenarios.py)


@pytest.mark.parametrize("params", [FULL.crossover, QUICK.crossover], ids=["full", "quick"])
def test_each_hybrid_names_two_swept_parts_and_runs_auto_with_both_gains(params):
    cfgs = configs(params)
    names = {c["name"] for c in swept(cfgs)}
    hybrids = [c for c in cfgs if "parts" in c]
    assert sorted({c["kind"] for c in hybrids}) == sorted(HYBRIDS)
    assert len(hybrids) == len(HYBRIDS) * len(params.tops)
    for h in hybrids:
        event_part, frame_part = h["parts"]
        assert event_part in names and frame_part in names, h
        assert event_part == f"{h['source']}/{h['top']}"
        assert frame_part == f"frames/{params.frame_configs[0][0]}"
        sc = scenario(h, 0.3, 5.0, 0, 7.0, 0.5, classical_gain_per_s=13.0)
        assert sc.settings.mode == "auto" and sc.settings.source == h["source"]
        assert (sc.settings.lambda_per_s, sc.settings.lambda_classical_per_s) == (7.0, 13.0)
        assert sc.frame_camera.frame_rate_hz == params.frame_configs[0][1]


def _hand_span(v: float, a: float, run_s: float) -> tuple[float, float]:
    """Travel (m) and time at full speed (s; speed >= 99 % of v, as ``target_span`` counts it) within
    ``run_s`` after the onset, worked out by hand."""
    t_acc, d_acc = v / a, v * v / (2 * a)
    t_cruise = CRUISE_M / v
    near = 0.01 * v / a  # the time within 1 % of v at each end of the acceleration and of the stop
    if run_s <= t_acc:
        return 0.5 * a * run_s**2, max(0.0, run_s - (t_acc - near))
    if run_s <= t_acc + t_cruise:
        return d_acc + v * (run_s - t_acc), near + run_s - t_acc
    t_stop = min(run_s - t_acc - t_cruise, v / a)
    return d_acc + CRUISE_M + v * t_stop - 0.5 * a * t_stop**2, near + t_cruise + min(t_stop, near)


@pytest.mark.parametrize("speed, accel", [(0.1, 2.0), (0.3, 5.0), (0.9, 5.0), (1.5, 2.0), (1.5, 5.0)])
def test_target_span_is_the_sudden_starts_own_kinematics(speed, accel):
    p = FULL.crossover
    span = target_span(p, speed, accel)
    travel, at_top = _hand_span(speed, accel, p.duration_s)
    assert span["run_after_onset_s"] == pytest.approx(p.duration_s)
    assert span["travel_m"] == pytest.approx(travel, abs=2e-3)  # the 1 ms sampling of the path
    assert span["at_top_speed_s"] == pytest.approx(at_top, abs=2e-3)  # the 1 ms sampling
