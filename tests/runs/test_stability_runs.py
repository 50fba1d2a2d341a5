"""The oscillation rule and the toward-the-target latencies on real closed-loop runs of the project's
runner: the AVF on the textured top (issue 18), 1.4 s each (the onset at 0.5 s, its ramp and settle
time, one 0.5 s segment)."""

from __future__ import annotations

import numpy as np
import pytest

from evservo.loop import builtin
from evservo.runs.run import run_scenario
from evservo.runs.stability import DEFAULT_STABILITY, StabilityConfig, oscillation

pytestmark = pytest.mark.slow  # closed-loop runs

DURATION_S = 1.4
LOW, HIGH = 2.0, 30.0  # 1/s


def _run(lam: float):
    sc = builtin("sudden-start-textured").with_overrides(mode="events", source="avf", lambda_per_s=lam)
    return run_scenario(sc, duration_s=DURATION_S, stability=StabilityConfig())


@pytest.fixture(scope="module")
def runs():
    return {lam: _run(lam) for lam in (LOW, HIGH)}


def test_summary_reports_the_verdict_and_its_figures(runs):
    for r in runs.values():
        s = r.summary
        assert isinstance(s["oscillating"], bool)
        assert s["oscillation_judged_s"] >= DEFAULT_STABILITY.segment_s
        assert s["oscillation_px"] is not None and s["camera_reversals"] >= 0


def test_low_gain_is_not_oscillating(runs):
    assert runs[LOW].summary["oscillating"] is False


def test_higher_gain_has_the_larger_periodic_part(runs):
    # the AVF's centre jitters with the relative motion; a higher gain turns that into camera motion
    assert runs[HIGH].summary["oscillation_px"] > 2 * runs[LOW].summary["oscillation_px"]


def test_an_oscillation_added_to_a_real_trace_is_flagged(runs):
    # ground truth by construction: ±5 px at 5 Hz on top of the low-gain run's own lag and jitter
    tr = runs[LOW].trace.arrays
    t, e = tr["time_s"], tr["target_px"].astype(float)
    added = e + np.column_stack([5.0 * np.sin(2 * np.pi * 5.0 * t), np.zeros_like(t)]) * (t >= 0.5)[:, None]
    target_xy = tr["object_pose"][:, 0, :2]
    assert not oscillation(t, e, target_xy, 0.5).oscillating
    v = oscillation(t, added, target_xy, 0.5)
    assert v.oscillating and v.amplitude_px == pytest.approx(5.0, rel=0.2)


def test_toward_latencies_on_a_real_run(runs):
    s, tr = runs[HIGH].summary, runs[HIGH].trace.arrays
    for k in ("first_toward_command_s", "toward_2mm_s", "backward_excursion_mm"):
        assert s[k] is not None and s[k] >= 0
    # a component along the target's motion is at most the command's norm, a displacement along it at
    # most the displacement: the toward figures cannot come before the norm-based ones
    assert s["first_toward_command_s"] >= s["command_latency_s"]
    assert s["toward_2mm_s"] >= s["response_latency_s"]
    # recomputed from the trace along the path's own heading (-90°: world -y), not the poses' differences
    t, onset = tr["time_s"], s["motion_onset_s"]
    i0 = int(np.flatnonzero(t >= onset - 1e-9)[0])
    along = -(tr["camera_xyz_m"][i0:, 1] - tr["camera_xyz_m"][i0, 1])
    assert s["backward_excursion_mm"] == pytest.approx(1e3 * max(0.0, -along.min()), abs=1e-3)
    first_2mm = t[i0 + int(np.argmax(along >= 0.002))] - onset
    assert s["toward_2mm_s"] == pytest.approx(first_2mm, abs=1e-9)
    cmd_along = -tr["command_world_m_s"][:, 1]
    hit = np.flatnonzero((t >= onset - 1e-9) & (cmd_along >= 0.01))
    assert s["first_toward_command_s"] == pytest.approx(t[hit[0]] - onset, abs=1e-9)


def _frames(lam: float):
    sc = builtin("sudden-start").with_overrides(mode="classical", lambda_classical_per_s=lam)
    return run_scenario(sc, duration_s=DURATION_S, stability=StabilityConfig()).summary


def test_the_frame_servo_beyond_its_discrete_delay_limit_is_flagged_and_below_it_is_not():
    # independent of the rule: a servo sampled at T = 1/30 s with a delay of at least one frame is unstable
    # for λT > 1 (docs: the discrete limit on λT is 1, 0.62, 0.45 for 1, 2, 3 frames of delay)
    T = 1.0 / builtin("sudden-start").frame_camera.frame_rate_hz
    fast, slow = 60.0, 4.0
    assert fast * T > 1.0 and slow * T < 0.45
    assert _frames(fast)["oscillating"] is True
    assert _frames(slow)["oscillating"] is False
