"""Robot paths against closed-form kinematics and numerical derivatives."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from evservo.world.paths import Accelerate, Cruise, RobotPath, Stop, Turn, Wait


def test_wait_then_accelerate_covers_v_squared_over_2a():
    path = RobotPath(0.1, -0.2, 30.0, (Wait(1.0), Accelerate(0.4, 2.0), Cruise(1.0)))
    assert path.motion_onset_s == pytest.approx(1.0)
    s0 = path.state_at(1.0)
    assert (s0.x_m, s0.y_m, s0.speed_m_s) == pytest.approx((0.1, -0.2, 0.0))
    s1 = path.state_at(1.2)  # end of the ramp: 0.4 / 2.0 = 0.2 s
    d = 0.4**2 / (2 * 2.0)
    assert s1.speed_m_s == pytest.approx(0.4)
    assert (s1.x_m, s1.y_m) == pytest.approx(
        (0.1 + d * math.cos(math.radians(30)), -0.2 + d * math.sin(math.radians(30)))
    )
    s2 = path.state_at(2.2)
    assert math.hypot(s2.x_m - s1.x_m, s2.y_m - s1.y_m) == pytest.approx(0.4)
    assert path.scripted_duration_s == pytest.approx(2.2)


def test_after_the_last_segment_the_robot_goes_straight_on():
    path = RobotPath(0, 0, 0, (Accelerate(0.5, 5.0),))
    a, b = path.state_at(1.0), path.state_at(3.0)
    assert b.x_m - a.x_m == pytest.approx(1.0) and b.y_m == pytest.approx(0.0)


def test_full_circle_returns_to_its_start_at_constant_radius():
    r = 0.15
    path = RobotPath(0.2, 0.0, 90.0, (Accelerate(0.3, 10.0), Turn(360.0, radius_m=r)))
    t0 = 0.03  # end of ramp
    start = path.state_at(t0)
    period = 2 * math.pi * r / 0.3
    end = path.state_at(t0 + period)
    assert (end.x_m, end.y_m) == pytest.approx((start.x_m, start.y_m), abs=1e-12)
    # the centre lies r to the left of the heading at the start
    cx = start.x_m - r * math.sin(start.yaw_rad)
    cy = start.y_m + r * math.cos(start.yaw_rad)
    for t in np.linspace(t0, t0 + period, 17)[1:-1]:
        s = path.state_at(t)
        assert math.hypot(s.x_m - cx, s.y_m - cy) == pytest.approx(r)
        assert s.yaw_rate_rad_s == pytest.approx(0.3 / r)


def test_turn_in_place_keeps_position():
    path = RobotPath(0.0, 0.0, 0.0, (Turn(-90.0, yaw_rate_deg_s=45.0), Accelerate(0.1, 1.0)))
    s = path.state_at(1.0)
    assert (s.x_m, s.y_m, s.yaw_rad) == pytest.approx((0.0, 0.0, -math.pi / 4))
    assert path.state_at(2.0).yaw_rad == pytest.approx(-math.pi / 2)
    assert path.motion_onset_s == 0.0


def test_stop_and_go_and_speed_scale():
    path = RobotPath(0, 0, 0, (Accelerate(0.2, 1.0), Cruise(0.5), Stop(2.0), Wait(0.5), Accelerate(0.2, 1.0)))
    assert path.state_at(0.2 + 0.5 + 0.1 + 0.25).speed_m_s == 0.0
    assert path.max_speed_m_s == pytest.approx(0.2)
    fast = path.with_speed_scale(2.0)
    assert fast.max_speed_m_s == pytest.approx(0.4)
    assert fast.state_at(0.4).speed_m_s == pytest.approx(0.4)  # same accel: ramp twice as long


def test_cruise_by_distance_keeps_the_geometry_when_speed_is_scaled():
    path = RobotPath(0, 0, 0, (Accelerate(0.2, 2.0), Cruise(distance_m=0.3), Stop(2.0)))
    for scale in (0.5, 1.0, 3.0):
        p = path.with_speed_scale(scale)
        v = 0.2 * scale
        end = p.state_at(p.scripted_duration_s + 1.0)
        assert end.x_m == pytest.approx(0.3 + v * v / 2.0)  # ramp up + cruise + ramp down: 2·v²/(2a)
        assert end.speed_m_s == 0.0


def test_no_motion_has_no_onset():
    assert RobotPath(0, 0, 0, (Wait(2.0),)).motion_onset_s is None


@pytest.mark.parametrize(
    "build, key",
    [
        (lambda: Accelerate(-0.1, 1.0), "Accelerate.speed_m_s must be >= 0"),
        (lambda: Accelerate(0.1, 0.0), "Accelerate.accel_m_s2 must be > 0"),
        (lambda: Wait(-1.0), "Wait.duration_s"),
        (lambda: Cruise(float("nan")), "Cruise.duration_s"),
        (lambda: Cruise(1.0, 0.5), "exactly one of duration_s or distance_m"),
        (lambda: RobotPath(0, 0, 0, (Cruise(distance_m=0.1),)), r"segments\[0\] \(cruise\) gives distance_m"),
        (lambda: Turn(0.0), "Turn.angle_deg"),
        (lambda: Stop(0.0), "Stop.decel_m_s2"),
        (
            lambda: RobotPath(0, 0, 0, (Accelerate(0.1, 1.0), Wait(1.0))),
            r"segments\[1\] \(wait\) needs the robot at rest",
        ),
        (lambda: RobotPath(0, 0, 0, (Accelerate(0.1, 1.0), Turn(90.0))), r"segments\[1\] \(turn\) has radius_m = 0"),
        (lambda: RobotPath(0, 0, 0, ("cruise",)), r"segments\[0\] must be one of"),
    ],
)
def test_bad_segments_name_the_field(build, key):
    with pytest.raises(ValueError, match=key):
        build()


segment = st.one_of(
    st.builds(Accelerate, st.floats(0.0, 1.0), st.floats(0.2, 20.0)),
    st.builds(Cruise, st.floats(0.0, 1.0)),
    st.builds(Turn, st.floats(-400, 400).filter(lambda a: abs(a) > 1), st.floats(0.05, 1.0), st.floats(10, 360)),
    st.builds(Stop, st.floats(0.2, 20.0)),
)


@settings(max_examples=60, deadline=None)
@given(segs=st.lists(segment, min_size=1, max_size=6))
def test_velocity_is_the_derivative_of_position(segs):
    """Central differences of the closed-form pose equal speed·(cos yaw, sin yaw), and the pose is
    continuous across segment boundaries."""
    path = RobotPath(0.0, 0.0, 0.0, tuple(segs))
    h = 1e-6
    for t in np.linspace(0.0, path.scripted_duration_s + 0.5, 40)[1:]:
        a, b, s = path.state_at(t - h), path.state_at(t + h), path.state_at(t)
        v = np.array([b.x_m - a.x_m, b.y_m - a.y_m]) / (2 * h)
        assert v == pytest.approx([s.speed_m_s * math.cos(s.yaw_rad), s.speed_m_s * math.sin(s.yaw_rad)], abs=2e-4)
        assert math.hypot(b.x_m - a.x_m, b.y_m - a.y_m) <= 2 * h * 1.0 + 1e-12  # speeds ≤ 1 m/s: no jumps
        assert s.speed_m_s >= 0
