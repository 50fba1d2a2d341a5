"""The map's key cells (``evservo reproduce --only crossover``, docs/results.md "The map"), re-run and
asserted as measured.

The servo is the project's default for every source: ωz only while the features' axis confidence is at
least 0.5 (``rotation_rule = "gated"``), translation scaled to the joint limits before rotation
(``limit_scaling = "separate"``), no estimator. Gains: each configuration's highest stable one under the
oscillation rule in the map's λ sweep (0.3 m/s, 5 m/s², seeds 0–3, grid 1…90 /s; Table 5.1): the event
sources' from :mod:`evservo.loop.gains` (the tracker 90 /s, the grid's top; the AVF 4 /s on the two-tone
top and 8 /s on the textured one), the frame camera 30 /s at the model's pipeline (30 fps, 10 ms exposure,
20.5 ms to its features) and 8 /s with three frames of delay (100 ms).

Scenarios: the built-in sudden starts (rest 0.5 s at the DVS image centre, 5 m/s² to the speed, cruise
0.45 m, stop), 1.5 s past the onset, seed 0. "Toward": ``first_toward_command_s`` (the first command with
1 cm/s along the target's motion); "holds": ``not lost`` (the robot's true centre never leaves the active
camera's image). The arm's bound is 1.09 m/s (the camera speed it holds over 20 ms at most, in any run of
the map): 1.2 and 1.5 m/s are above it.

Measured on 2026-12-21 at seed 0 (asserted with two DVS packets of tolerance on each latency):
- Two-tone top, 0.3 m/s: toward the target the tracker at 38 ms, the frame camera at 59 ms, the AVF at
  339 ms (it needs 0.09 m of travel: tests/loop/test_physical_bounds.py); all hold. The tracker's first
  command is that one (a cluster is tracked once it has lived 25 ms, ``TrackerConfig.tracked_min_age_taus``,
  issue 18's fix). Under the old rule (tracked from its first support) it commanded at 14 ms, away from
  the target: the first supported cluster sat on the robot's trailing edge, 12.6 px behind s_d.
- Textured top, 0.3 m/s: toward the target the tracker at 39 ms, the AVF at 56 ms, a three-frame camera
  at 139 ms; all hold. The tracker's first command (33 ms) still goes backwards on this top
  (docs/results.md, issue 18: its centroid falls behind s_d in the first pixel of travel).
- Below the arm's bound (0.9 m/s) every source holds, on either top.
- Two-tone top, 1.2 m/s: the tracker and the model's frame camera hold, a three-frame camera loses.
- Two-tone top, 1.5 m/s: the tracker holds, the model's frame camera loses.
Under the old servo's gains (the reversal rule's picks: AVF 2 / 1 /s, tracker 4 / 1 /s) the event
sources lost the textured top at 0.9 m/s and the AVF the two-tone top from 0.9 m/s.
"""

from __future__ import annotations

import pytest

from evservo.loop import BUILTIN
from evservo.loop.gains import source_gain_per_s
from evservo.runs.run import run_scenario

pytestmark = pytest.mark.slow

ACCEL_M_S2 = 5.0
AFTER_ONSET_S = 1.5
THREE_FRAMES_S = 3 / 30.0  # 100 ms: three frame periods at 30 fps
TOPS = {"two_tone": "sudden-start", "textured": "sudden-start-textured"}
FRAME_GAIN_PER_S = {None: 30.0, THREE_FRAMES_S: 8.0}  # the map's picks, model pipeline and three frames
PACKET_S = 1e-3


def _run(source: str, top: str, speed_m_s: float, frame_delay_s: float | None = None) -> dict:
    """One sudden start: ``source`` "avf" / "tracker" (events mode) or "frames" (classical mode)."""
    sc = BUILTIN[TOPS[top]](speed_m_s, ACCEL_M_S2)
    if source == "frames":
        lam = FRAME_GAIN_PER_S[frame_delay_s]
        sc = sc.with_overrides(mode="classical", frame_delay_s=frame_delay_s, lambda_classical_per_s=lam, seed=0)
    else:
        sc = sc.with_overrides(mode="events", source=source, lambda_per_s=source_gain_per_s(source, top), seed=0)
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
        ("textured", 0.3): {
            "avf": _run("avf", "textured", 0.3),
            "tracker": _run("tracker", "textured", 0.3),
            "frames_3": _run("frames", "textured", 0.3, THREE_FRAMES_S),
        },
        ("textured", 0.9): {s: _run(s, "textured", 0.9) for s in ("avf", "tracker")},
        ("two_tone", 0.9): {s: _run(s, "two_tone", 0.9) for s in ("avf", "frames")},
        ("two_tone", 1.2): {
            "tracker": _run("tracker", "two_tone", 1.2),
            "frames": _run("frames", "two_tone", 1.2),
            "frames_3": _run("frames", "two_tone", 1.2, THREE_FRAMES_S),
        },
        ("two_tone", 1.5): {s: _run(s, "two_tone", 1.5) for s in ("tracker", "frames")},
    }


def _toward_ms(summary: dict) -> float:
    assert summary["first_toward_command_s"] is not None, "the arm was never commanded toward the target"
    return 1e3 * summary["first_toward_command_s"]


def test_two_tone_top_the_tracker_commands_toward_the_target_first_then_frames_then_the_avf(cells):
    c = cells[("two_tone", 0.3)]
    tol = 2e3 * PACKET_S
    assert _toward_ms(c["tracker"]) == pytest.approx(38, abs=tol)
    assert c["tracker"]["command_latency_s"] == c["tracker"]["first_toward_command_s"]  # its first goes toward
    assert _toward_ms(c["frames"]) == pytest.approx(59, abs=tol)
    assert _toward_ms(c["avf"]) == pytest.approx(339, abs=tol)
    assert not any(s["lost"] for s in c.values())


def test_textured_top_both_event_sources_command_toward_it_before_a_three_frame_camera(cells):
    c = cells[("textured", 0.3)]
    tol = 2e3 * PACKET_S
    assert _toward_ms(c["tracker"]) == pytest.approx(39, abs=tol)
    assert _toward_ms(c["avf"]) == pytest.approx(56, abs=tol)
    assert _toward_ms(c["frames_3"]) == pytest.approx(139, abs=tol)
    assert not any(s["lost"] for s in c.values())


def test_below_the_arms_bound_every_source_holds(cells):
    assert not cells[("textured", 0.9)]["tracker"]["lost"]
    assert not cells[("textured", 0.9)]["avf"]["lost"]
    assert not cells[("two_tone", 0.9)]["avf"]["lost"]
    assert not cells[("two_tone", 0.9)]["frames"]["lost"]  # the frame camera segments both tops alike


def test_above_the_arms_bound_the_tracker_and_the_model_camera_hold_1_2_m_s_a_three_frame_camera_loses(cells):
    c = cells[("two_tone", 1.2)]
    assert not c["tracker"]["lost"] and not c["frames"]["lost"]
    assert c["frames_3"]["lost"]


def test_at_1_5_m_s_the_tracker_holds_and_the_frame_camera_loses(cells):
    c = cells[("two_tone", 1.5)]
    assert not c["tracker"]["lost"]
    assert c["frames"]["lost"]
