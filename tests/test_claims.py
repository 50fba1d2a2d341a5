"""The paper's claim, measured in the simulation (slow: closed-loop runs of 3 simulated seconds).

Scenario ``sudden-start``: the robot rests at the DVS image centre for 0.5 s, accelerates at
5 m/s² to the speed under test, cruises 0.45 m to the image's right and stops. The robot's top
is at its URDF height, 0.06 m, seen from 0.54 m at the home pose (before World.set_robot_pose
placed the URDF link frame it sat at 0.020 m, seen from 0.58 m; the figures of that geometry are
quoted as "before"). Gains, with each source's own rate and latency:

- classical (frame camera, 30 Hz, one frame of latency): λ = 20 /s, the highest stable one of the
  offline sweep ``scripts/sweep_lambda.py`` at 0.3 m/s (stable = never lost and at most four
  reversals of the camera's velocity; λ = 25 gives 11 reversals);
- events / auto (DVS packets at 125 Hz): λ = 60 /s, the built-in default. The sweep's rule now
  returns 4 (λ = 8 gave 6 reversals, 12…60 gave 0–3), but that verdict is seed noise: over seeds
  0–3 every λ of 4, 8, 12, 60 has runs with 0–6 reversals and the same max error (20–23 px), and
  ``compare --lambda 4`` gives the max errors of λ = 60 within 4.1 px up to 0.9 m/s, the same
  latencies and the same lost verdicts. The AVF servo is bounded by the 0.6 m/s twist limit, so
  its behaviour hardly depends on λ; auto's classical stage runs at the classical λ = 20 /s.

Measured (``evservo compare sudden-start --speeds 0.1,...,1.2 --modes auto,classical,events``,
README "Headless runs"):

- auto and classical both hold 0.9 m/s (max error 55.7 and 44.2 DVS px) and both lose 1.0 m/s
  (66.1 and 64.3 px): at that speed both servos are capped by the same 0.6 m/s twist limit and
  the robot leaves the active camera's image. Before, auto held 1.0 m/s (59.8 px) where classical lost it
  (54.6 px, in the frame camera's narrower room): with the robot seen from 0.54 m its image is
  7 % larger and auto's lag at 1.0 m/s (66 px) exceeds the DVS's 64 px of room too. The claim
  "auto tracks 1.0 m/s where classical loses it" no longer holds.
- The paper's latency claim does NOT show: classical responds in 92 ms at every speed; auto
  (and events) respond only once the robot has moved 0.09 m — the length of a uniform half of its
  two-tone top — because a pixel yields its first transition only when the second edge arrives
  (Δt = L / v): 0.356 s at 0.3 m/s, 0.220 s at 1.0 m/s (≤ 30 ms more than the travel time).
- Up to 0.6 m/s the classical servo tracks with 3.7–13× smaller max image error (4.0–7.1× rms)
  than the AVF servo, whose features exist only while there is relative motion (no features →
  zero command: stick-slip); at 0.3 m/s 21.4 against 4.6 px.
"""

from __future__ import annotations

import dataclasses
import math

import pytest

from evservo.run import run_scenario
from evservo.world.scenarios import builtin

pytestmark = pytest.mark.slow

LAMBDA_EVENTS = 60.0
LAMBDA_CLASSICAL = 20.0
HALF_TOP_M = 0.09  # a uniform half of the robot's top (assets/urdf/make_urdf.py)
ACCEL_M_S2 = 5.0
ONSET_S = 0.5


def _summary(mode: str, speed: float) -> dict:
    sc = builtin("sudden-start").with_overrides(
        mode=mode, speed_m_s=speed, lambda_per_s=LAMBDA_EVENTS, lambda_classical_per_s=LAMBDA_CLASSICAL
    )
    # The figures above were measured with the TinyRenderer (point-sampled pixels). With the fast
    # renderer's area coverage auto holds 1.0 m/s by a hair (max error 63.4 of 64 DVS px; classical
    # still loses it, 64.3 px): to be measured again before these claims move to it.
    sc = dataclasses.replace(sc, renderer="pybullet")
    return run_scenario(sc, speed_m_s=speed).summary


def _time_to_cover_s(distance_m: float, speed: float) -> float:
    """Time from the onset until the robot has covered ``distance_m`` (ramp at ACCEL_M_S2, then cruise)."""
    ramp_m = speed**2 / (2 * ACCEL_M_S2)
    if distance_m <= ramp_m:
        return math.sqrt(2 * distance_m / ACCEL_M_S2)
    return speed / ACCEL_M_S2 + (distance_m - ramp_m) / speed


@pytest.fixture(scope="module")
def runs():
    return {(m, v): _summary(m, v) for m in ("auto", "classical") for v in (0.3, 0.9, 1.0)}


def test_auto_and_classical_both_hold_0_9_m_s_and_both_lose_1_m_s(runs):
    """Measured: both hold 0.3 and 0.9 m/s, both lose 1.0 m/s (before the fix auto held 1.0 m/s)."""
    for speed in (0.3, 0.9):
        assert not runs[("auto", speed)]["lost"] and not runs[("classical", speed)]["lost"], speed
    assert runs[("auto", 1.0)]["lost"]
    assert runs[("classical", 1.0)]["lost"]


def test_event_response_waits_for_the_robot_to_cross_a_uniform_half_of_its_top(runs):
    for speed in (0.3, 1.0):
        lat = runs[("auto", speed)]["response_latency_s"]
        expected = _time_to_cover_s(HALF_TOP_M, speed)
        # measured: 0.356 − 0.330 s at 0.3 m/s, 0.220 − 0.190 s at 1.0 m/s (before the fix the same)
        assert 0.0 <= lat - expected <= 0.04, (speed, lat, expected)
        # measured: stage 1 → 2 at 0.848 s (0.3 m/s) and 0.712 s (1.0 m/s)
        assert runs[("auto", speed)]["stage_switch_times_s"][0] == pytest.approx(ONSET_S + lat, abs=0.03)


def test_classical_responds_within_about_three_frames_and_sooner_than_auto(runs):
    for speed in (0.3, 1.0):
        lat_c = runs[("classical", speed)]["response_latency_s"]
        assert lat_c <= 0.11  # measured 0.092 s at every speed (before: 0.100 s, 0.108 s at 0.1 m/s)
        assert runs[("auto", speed)]["response_latency_s"] > lat_c + 0.05


def test_classical_tracks_more_closely_at_moderate_speed(runs):
    # measured at 0.3 m/s: classical 4.6 px, auto 21.4 px (4.7×); before: 4.0 and 19.8 px (5.0×)
    assert runs[("classical", 0.3)]["max_error_px"] < 8.0
    assert runs[("auto", 0.3)]["max_error_px"] > 3 * runs[("classical", 0.3)]["max_error_px"]
