"""Physical bounds of the AVF that hold whatever the gains, thresholds or model figures: with the arm
still, a pixel of the two-tone top yields its first polarity transition only when the second edge
reaches it, so no active visual feature can exist before the robot has moved the length of one
uniform half of its top (read from the URDF: 0.09 m), to within one pixel of the DVS's footprint on
the top's plane. (The textured top's bound, its 5 mm line width, is in tests/loop/test_textured.py;
the frame source's, its first frame plus its delay, in tests/loop/test_loop.py.)

The run is the built-in sudden start with the stage held at 1 and the sensor as shipped (threshold
mismatch and background noise on): noise is part of what the bound must survive.
"""

from __future__ import annotations

import math

import area_model
import pytest

from evservo.loop import DVS, ClosedLoop, builtin
from evservo.world import assets

pytestmark = pytest.mark.slow  # closed-loop runs of a simulated second


def _half_top_length_m() -> float:
    """The x length (m) of the two-tone top's two boxes in the URDF (both halves alike)."""
    boxes = area_model.top_boxes(assets.mobile_robot_top_urdf("two_tone"))
    lengths = [x_hi - x_lo for x_lo, x_hi, *_ in boxes]
    assert len(boxes) == 2 and math.isclose(*lengths), boxes
    return lengths[0]


def _first_avf_travel(speed_m_s: float) -> tuple[float, float]:
    """(travel of the robot when the first AVF exists, m; one DVS pixel on the top's plane, m)."""
    sc = builtin("sudden-start").with_overrides(speed_m_s=speed_m_s, duration_s=1.2).with_settings(forced_stage=1)
    loop = ClosedLoop(sc, sd={})
    w = loop.world
    top_z = w.config.table_height_m + w.robot_top_height_m(0)
    m_per_px = (w.camera_pose(DVS)[2, 3] - top_z) / w.intrinsics(DVS)[0, 0]
    start = sc.target.state_at(0.0)
    travel = math.inf
    try:
        while loop.snapshot.sim_time_s < sc.duration_s - 1e-9:
            snap = loop.step()
            if snap.pipeline_result is not None and snap.pipeline_result.avf is not None:
                now = sc.target.state_at(snap.sim_time_s)
                travel = math.hypot(now.x_m - start.x_m, now.y_m - start.y_m)
                break
    finally:
        loop.close()
    return travel, m_per_px


@pytest.mark.parametrize("speed_m_s", [0.3, 0.9])
def test_no_avf_before_the_robot_has_moved_a_uniform_half_of_its_two_tone_top(speed_m_s):
    half = _half_top_length_m()
    assert half == pytest.approx(0.09)
    travel, px = _first_avf_travel(speed_m_s)
    assert math.isfinite(travel), "no AVF at all within the run: the bound would hold vacuously"
    assert travel >= half - px, (travel, half, px)  # measured: 92.7 mm at 0.3 and at 0.9 m/s (px = 4.8 mm)
