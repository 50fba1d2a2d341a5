"""Events: dtype, validating constructor, packets by time, time conversion."""

import numpy as np
import pytest

from evservo.events import (
    DVS128,
    EVENT_DTYPE,
    SensorSize,
    concatenate,
    make_events,
    packets_by_time,
    seconds_to_us,
    us_to_seconds,
    validate_events,
)


def test_dtype_matches_tonic_field_names():
    assert EVENT_DTYPE.names == ("t", "x", "y", "p")
    assert EVENT_DTYPE["t"] == np.int64 and EVENT_DTYPE["p"] == np.int8


def test_make_events_roundtrip():
    ev = make_events([1, 2, 2, 5], [0, 127, 3, 4], [0, 5, 127, 9], [1, 0, 1, 0], DVS128)
    assert ev.dtype == EVENT_DTYPE
    assert ev["x"].tolist() == [0, 127, 3, 4]


@pytest.mark.parametrize(
    "kwargs, words",
    [
        (dict(t=[3, 2], x=[0, 0], y=[0, 0], p=[1, 1]), "sorted"),
        (dict(t=[1, 2], x=[0, 128], y=[0, 0], p=[1, 1]), "'x' must be in 0..127"),
        (dict(t=[1, 2], x=[0, 1], y=[200, 0], p=[1, 1]), "'y' must be in 0..127"),
        (dict(t=[1, 2], x=[0, 1], y=[0, 0], p=[1, -1]), "'p'"),
        (dict(t=[1, 2], x=[0, 1], y=[0, 0], p=[1]), "equal length"),
        (dict(t=[1.5, 2], x=[0, 1], y=[0, 0], p=[1, 0]), "whole numbers"),
    ],
)
def test_make_events_rejects_bad_input(kwargs, words):
    with pytest.raises(ValueError, match=words.replace("(", r"\(").replace(".", r"\.")):
        make_events(sensor_size=DVS128, **kwargs)


def test_validate_rejects_wrong_dtype():
    bad = np.zeros(3, dtype=[("t", "<f8"), ("x", "<u2"), ("y", "<u2"), ("p", "i1")])
    with pytest.raises(ValueError, match="EVENT_DTYPE"):
        validate_events(bad, DVS128)


def test_sensor_size_rejects_nonsense():
    with pytest.raises(ValueError, match="width"):
        SensorSize(0, 128)


def test_packets_cover_stream_in_order_with_empty_gaps():
    t = np.array([0, 10, 999, 1000, 3500], dtype=np.int64)
    ev = make_events(t, np.zeros(5), np.zeros(5), np.ones(5), DVS128)
    packets = list(packets_by_time(ev, 1000))
    assert [len(p) for p in packets] == [3, 1, 0, 1]
    assert np.array_equal(concatenate(packets), ev)


def test_time_conversion_is_one_place_and_exact_at_us():
    assert seconds_to_us(1.234567) == 1_234_567
    assert us_to_seconds(2_500_000) == 2.5
    assert np.array_equal(seconds_to_us(np.array([0.0, 1e-6])), [0, 1])


def test_a_float_converts_as_the_same_time_in_an_array_does():
    """The scalar path (plain Python, for the loop) and the array path (numpy's rint) agree exactly."""
    rng = np.random.default_rng(3)
    seconds = np.concatenate(
        (rng.uniform(-1e3, 1e3, 20_000), np.arange(20_000) * 1e-3, np.arange(20_000) * 5e-7, [2.5e-6, 3.5e-6, -2.5e-6])
    )
    scalar = [seconds_to_us(float(s)) for s in seconds]
    assert all(type(v) is int for v in scalar)
    assert np.array_equal(scalar, seconds_to_us(seconds))
