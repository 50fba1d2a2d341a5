"""The map's key cells under the servo of issue 18 (``evservo reproduce --only crossover``, docs/results.md
"The map"), re-run and asserted as measured.

The servo is the project's default for every source: ωz only while the features' axis confidence is at
least 0.5 (``rotation_rule = "gated"``), translation scaled to the joint limits before rotation
(``limit_scaling = "separate"``), no estimator. Gains: each configuration's highest stable one under the
oscillation rule in the map's λ sweep (0.3 m/s, 5 m/s², seeds 0–3, grid 1…90 /s): the event tracker
90 /s (the grid's top), the AVF 4 /s on the two-tone top and 8 /s on the textured one (16 /s on seeds 0
and 1 alone), the frame camera 30 /s at the model's pipeline (30 fps, 10 ms exposure, 20.5 ms to its
features).

Scenarios: the built-in sudden starts (rest 0.5 s, 5 m/s² to the speed, cruise 0.45 m, stop), 1.5 s past
the onset, seed 0. "Toward": ``first_toward_command_s`` (the first command with 1 cm/s along the target's
motion); "holds": ``not lost``. The arm's bound is 1.09 m/s (the camera speed it holds over 20 ms at most,
in any run of the map): 1.5 m/s is above it.

Measured (asserted with two DVS packets of tolerance on each latency):
- Two-tone top, 0.3 m/s: toward the target the tracker at 38 ms, the frame camera at 59 ms, the AVF at
  339 ms; all hold. The tracker's is its default since issue 18's fix (a cluster is tracked once it has
  lived 25 ms, ``TrackerConfig.tracked_min_age_taus``; seed 0, 2026-12-21): its first command is that
  one, and the camera never moves backwards. Under the old rule (tracked from its first support, the
  map's runs) 16 ms, after a first command at 14 ms away from the target and 0.15 mm of backward motion.
- Textured top, 0.9 m/s (below the arm's bound): the tracker, the AVF and the frame camera all hold.
- Two-tone top, 1.5 m/s (above it): the tracker holds, the frame camera loses.
"""

from __future__ import annotations

import pytest

from evservo.loop import BUILTIN
from evservo.runs.run import run_scenario

pytestmark = pytest.mark.slow

ACCEL_M_S2 = 5.0
AFTER_ONSET_S = 1.5
TOPS = {"two_tone": "sudden-start", "textured": "sudden-start-textured"}
GAINS_PER_S = {("avf", "two_tone"): 4.0, ("avf", "textured"): 8.0, ("tracker", "two_tone"): 90.0}
GAINS_PER_S[("tracker", "textured")] = 90.0
FRAME_GAIN_PER_S = 30.0
PACKET_S = 1e-3


def _run(source: str, top: str, speed_m_s: float) -> dict:
    sc = BUILTIN[TOPS[top]](speed_m_s, ACCEL_M_S2)
    if source == "frames":
        sc = sc.with_overrides(mode="classical", lambda_classical_per_s=FRAME_GAIN_PER_S, seed=0)
    else:
        sc = sc.with_overrides(mode="events", source=source, lambda_per_s=GAINS_PER_S[(source, top)], seed=0)
    assert (sc.settings.rotation_rule, sc.settings.arm.limit_scaling, sc.settings.estimator) == (
        "gated",
        "separate",
        "none",
    ), "the defaults these cells were measured under"
    onset = sc.target.motion_onset_s
    return run_scenario(sc, duration_s=onset + AFTER_ONSET_S, speed_m_s=speed_m_s).summary


@pytest.fixture(scope="module")
def cells():
    return {
        ("two_tone", 0.3): {s: _run(s, "two_tone", 0.3) for s in ("avf", "tracker", "frames")},
        ("textured", 0.9): {s: _run(s, "textured", 0.9) for s in ("avf", "tracker")},
        ("two_tone", 0.9): {"frames": _run("frames", "two_tone", 0.9)},
        ("two_tone", 1.5): {s: _run(s, "two_tone", 1.5) for s in ("tracker", "frames")},
    }


def _toward_ms(summary: dict) -> float:
    assert summary["first_toward_command_s"] is not None, "the arm was never commanded toward the target"
    return 1e3 * summary["first_toward_command_s"]


def test_two_tone_top_the_tracker_commands_toward_the_target_first_then_frames_then_the_avf(cells):
    c = cells[("two_tone", 0.3)]
    tol = 2e3 * PACKET_S
    assert _toward_ms(c["tracker"]) == pytest.approx(38, abs=tol)
    assert _toward_ms(c["frames"]) == pytest.approx(59, abs=tol)
    assert _toward_ms(c["avf"]) == pytest.approx(339, abs=tol)
    assert not any(s["lost"] for s in c.values())


def test_below_the_arms_bound_every_source_holds(cells):
    assert not cells[("textured", 0.9)]["tracker"]["lost"]
    assert not cells[("textured", 0.9)]["avf"]["lost"]
    assert not cells[("two_tone", 0.9)]["frames"]["lost"]  # the frame camera segments both tops alike


def test_above_the_arms_bound_the_tracker_holds_and_the_frame_camera_loses(cells):
    c = cells[("two_tone", 1.5)]
    assert not c["tracker"]["lost"]
    assert c["frames"]["lost"]
