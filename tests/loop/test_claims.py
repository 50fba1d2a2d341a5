"""The map's key cells (``evservo reproduce``, section 5 "When events win"), re-run and asserted as measured.

Scenarios: the built-in ``sudden-start`` (two-tone top) and ``sudden-start-textured``: the robot rests at
the DVS image centre for 0.5 s, then accelerates at 5 m/s² to the speed under test, cruises 0.45 m to the
image's right and stops; each run lasts 1.5 s past the onset, as the map's do. Seed 0 (the map's four
seeds agree to within 1 ms on every command latency here).

Model (docs/model.md): the DVS in 1 ms packets (ESIM-style sampling, ≤ 0.5 px per render); the frame
camera at 30 fps, 10 ms exposure, delay from the exposure midpoint to features 20.5 ms (the model's
pipeline) or 100 ms (three frames); the PA10 with a 2 ms command cycle and the URDF's joint limits.

Gains (the map's Table 5.1: each configuration's highest stable gain of the λ sweep at 0.3 m/s, 5 m/s²,
4 seeds, grid 1, 2, 4, 8, 16, 30, 60, 90 /s): AVF 2 /s (two-tone), 1 /s (textured); event tracker 4 /s
(two-tone), 1 /s (textured); frame camera 30 /s (model pipeline), 8 /s (three frames).

"Command latency": from the onset to the first non-zero arm command (``summary["command_latency_s"]``).
"Holds": the robot's true centre never leaves the active camera's image (``not summary["lost"]``).

Measured (the figures asserted below, with two DVS packets of tolerance on each latency):
- Two-tone top, 0.3 m/s: the event tracker commands at 38 ms, the frame camera at 59 ms, the paper's
  AVF at 339 ms (it needs 0.09 m of travel: tests/loop/test_physical_bounds.py); all three hold.
- Textured top, 0.3 m/s: tracker 67 ms, AVF 56 ms, a three-frame camera 139 ms; all hold.

The tracker's figures are those of its default since issue 18's fix (a cluster is tracked once it has
lived 25 ms, ``TrackerConfig.tracked_min_age_taus``), measured at seed 0 on 2026-12-21. Under the old
rule (tracked from its first support) the last report measured 14 ms and 12 ms, and both were commands
away from the target: the first supported cluster sat on the robot's trailing edge (two-tone) or
mid-line (textured), 12.6 and 4.7 px behind s_d; at 1 /s on the textured top the old rule's first
command toward the target came at 66 ms, the new rule's first command (67 ms) goes toward it.
- Textured top, 0.9 m/s: the frame camera (model pipeline) holds, both event sources at their 1 /s lose.
- Two-tone top, 1.2 m/s: the tracker holds and the model's frame camera holds, a three-frame camera
  loses; the AVF loses from 0.9 m/s.
"""

from __future__ import annotations

import pytest

from evservo.loop import BUILTIN
from evservo.runs.run import run_scenario

pytestmark = pytest.mark.slow

ACCEL_M_S2 = 5.0
AFTER_ONSET_S = 1.5
THREE_FRAMES_S = 3 / 30.0  # 100 ms: three frame periods at 30 fps
TOPS = {"two_tone": "sudden-start", "textured": "sudden-start-textured"}
GAINS_PER_S = {
    ("avf", "two_tone"): 2.0,
    ("avf", "textured"): 1.0,
    ("tracker", "two_tone"): 4.0,
    ("tracker", "textured"): 1.0,
    ("frames", None): 30.0,
    ("frames", THREE_FRAMES_S): 8.0,
}
PACKET_S = 1e-3


def _run(source: str, top: str, speed_m_s: float, frame_delay_s: float | None = None) -> dict:
    """One sudden start: ``source`` "avf" / "tracker" (events mode) or "frames" (classical mode)."""
    sc = BUILTIN[TOPS[top]](speed_m_s, ACCEL_M_S2)
    if source == "frames":
        lam = GAINS_PER_S[("frames", frame_delay_s)]
        sc = sc.with_overrides(mode="classical", frame_delay_s=frame_delay_s, lambda_classical_per_s=lam, seed=0)
    else:
        sc = sc.with_overrides(mode="events", source=source, lambda_per_s=GAINS_PER_S[(source, top)], seed=0)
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
        ("textured", 0.9): {s: _run(s, "textured", 0.9) for s in ("avf", "tracker", "frames")},
        ("two_tone", 0.9): {"avf": _run("avf", "two_tone", 0.9)},
        ("two_tone", 1.2): {
            "tracker": _run("tracker", "two_tone", 1.2),
            "frames": _run("frames", "two_tone", 1.2),
            "frames_3": _run("frames", "two_tone", 1.2, THREE_FRAMES_S),
        },
    }


def _latency_ms(summary: dict) -> float:
    assert summary["command_latency_s"] is not None, "the arm was never commanded"
    return 1e3 * summary["command_latency_s"]


def test_two_tone_top_the_tracker_commands_first_then_frames_then_the_avf(cells):
    c = cells[("two_tone", 0.3)]
    tol = 2e3 * PACKET_S
    assert _latency_ms(c["tracker"]) == pytest.approx(38.0, abs=tol)
    assert _latency_ms(c["frames"]) == pytest.approx(59.0, abs=tol)
    assert _latency_ms(c["avf"]) == pytest.approx(339.0, abs=tol)
    assert all(not s["lost"] for s in c.values())


def test_textured_top_both_event_sources_command_before_a_three_frame_camera(cells):
    c = cells[("textured", 0.3)]
    tol = 2e3 * PACKET_S
    assert _latency_ms(c["tracker"]) == pytest.approx(67.0, abs=tol)
    assert _latency_ms(c["avf"]) == pytest.approx(56.0, abs=tol)
    assert _latency_ms(c["frames_3"]) == pytest.approx(139.0, abs=tol)
    assert all(not s["lost"] for s in c.values())


def test_textured_top_at_0_9_m_s_only_the_frame_camera_holds(cells):
    c = cells[("textured", 0.9)]
    assert not c["frames"]["lost"]
    assert c["avf"]["lost"] and c["tracker"]["lost"]


def test_two_tone_top_at_speed_the_tracker_holds_where_a_three_frame_camera_loses(cells):
    c = cells[("two_tone", 1.2)]
    assert not c["tracker"]["lost"] and not c["frames"]["lost"]
    assert c["frames_3"]["lost"]
    assert cells[("two_tone", 0.9)]["avf"]["lost"]
