"""The event tracker's contract: results independent of packet cuts (hypothesis), bad configurations and bad
input rejected with a ValueError naming what is wrong, and a rejected packet leaving the state untouched."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from synthetic import TwoToneObject, noise_events, stream

from evservo.events import DVS128, EVENT_DTYPE, SensorSize, empty_events
from evservo.pipeline import EventTracker, TrackerConfig

DURATION_US = 150_000
CONFIGS = (TrackerConfig(), TrackerConfig(max_clusters=3, support_threshold=4.0, switch_ratio=1.1))
"""The defaults, and a small tracker whose slots fill up (events dropped), with a low threshold and a tight
switch ratio so that the tracked cluster changes often."""


def _scene() -> np.ndarray:
    """Three objects that start one after the other, one leaving the view, and 0.5 Hz/px of noise (seeds,
    expiries, merges, events dropped when the slots are full, changes of the tracked cluster)."""
    objects = (
        TwoToneObject((20.0, 20.5), 0.0, 700.0, 32.0, 16.0, 0, 1),
        TwoToneObject((100.0, 100.5), math.pi, 300.0, 24.0, 24.0, 30_000, 1),
        TwoToneObject((110.0, 10.0), math.radians(95), 400.0, 20.0, 12.0, 60_000, 2),
    )
    parts = [o.events(DVS128, DURATION_US) for o in objects]
    return stream(*parts, noise_events(DVS128, 0.5, 0, DURATION_US, seed=11), seed=11)


EVENTS = _scene()


def _same(a, b) -> None:
    assert a.t_us == b.t_us and a.tracked_id == b.tracked_id and a.n_events >= 0
    assert a.clusters.tobytes() == b.clusters.tobytes()
    for name in ("centre_px", "velocity_px_s", "points_px"):
        x, y = getattr(a, name), getattr(b, name)
        assert (x is None) == (y is None) and (x is None or x.tobytes() == y.tobytes()), name
    assert a.orientation_rad == b.orientation_rad and a.axis_length_px == b.axis_length_px


@given(
    st.lists(st.integers(0, EVENTS.size), max_size=12),
    st.lists(st.integers(0, 3000), min_size=13, max_size=13),
    st.sampled_from(CONFIGS),
)
@settings(max_examples=40, deadline=None)
def test_results_do_not_depend_on_packet_cuts(cuts, slack_us, config):
    """Cut anywhere (empty packets too), report at any time after each packet's last event: each report equals
    that of a fresh tracker given every event so far in one packet and the same report time."""
    stops = sorted(set(cuts)) + [EVENTS.size]
    tracker = EventTracker(config, DVS128)
    start = 0
    for stop, slack in zip(stops, slack_us):
        last = int(EVENTS["t"][stop - 1]) if stop else 0
        t_end = last + slack
        got = tracker.process(EVENTS[start:stop], t_end)
        _same(got, EventTracker(config, DVS128).process(EVENTS[:stop], t_end))
        start = stop
    assert tracker.next_id > 3  # the scene does make clusters come and go


def test_the_scene_fills_the_slots_and_switches_the_tracked_cluster():
    """The small tracker of the hypothesis test fills its slots and changes its tracked cluster."""
    tracker = EventTracker(CONFIGS[1], DVS128)
    tracked = [
        tracker.process(EVENTS[(EVENTS["t"] >= t) & (EVENTS["t"] < t + 1000)], t + 1000).tracked_id
        for t in range(0, DURATION_US, 1000)
    ]
    assert len(set(tracked) - {-1}) >= 2
    full = EventTracker(CONFIGS[1], DVS128)
    assert max(full.process(EVENTS[k : k + 100]).clusters.size for k in range(0, EVENTS.size, 100)) == 3


BAD = [
    ("max_clusters", 0),
    ("max_clusters", 257),
    ("max_clusters", 2.5),
    ("max_clusters", True),
    ("initial_radius_px", 3.0),
    ("initial_radius_px", 60.0),
    ("min_radius_px", 0.1),
    ("max_radius_px", 3.0),
    ("claim_scale", 0.9),
    ("claim_scale", 11.0),
    ("position_tau_us", 0),
    ("position_tau_us", 2.5),
    ("velocity_tau_us", -1),
    ("support_tau_us", 0),
    ("support_threshold", 0.5),
    ("expire_support", 0.0),
    ("expire_support", 10.0),
    ("heading_min_speed_px_s", -1.0),
    ("merge_max_velocity_angle_deg", 181.0),
    ("switch_ratio", 0.99),
    ("switch_ratio", float("nan")),
    ("support_tau_us", float("inf")),
    ("claim_scale", "2"),
]


@pytest.mark.parametrize("field, value", BAD)
def test_bad_config_is_a_value_error_naming_the_field(field, value):
    with pytest.raises(ValueError, match=rf"TrackerConfig\.{field}\b"):
        TrackerConfig(**{field: value})


def test_config_messages_give_the_range():
    with pytest.raises(ValueError, match=r"in 1\.\.256"):
        TrackerConfig(max_clusters=0)
    with pytest.raises(ValueError, match=r"min_radius_px = 3\.2, max_radius_px = 51\.2"):
        TrackerConfig(initial_radius_px=100.0)
    with pytest.raises(ValueError, match=r"\(0, support_threshold = 10\.0\)"):
        TrackerConfig(expire_support=12.0)


def test_bad_construction():
    with pytest.raises(ValueError, match="SensorSize"):
        EventTracker(None, (128, 128))
    with pytest.raises(ValueError, match="TrackerConfig"):
        EventTracker({"max_clusters": 3}, DVS128)


def test_bad_packets_are_rejected_and_leave_the_state_unchanged():
    tracker = EventTracker(None, DVS128)
    half = EVENTS.size // 2
    tracker.process(EVENTS[:half], int(EVENTS["t"][half - 1]))
    before = tracker.process(empty_events(), int(EVENTS["t"][half - 1]))
    outside = EVENTS[half : half + 10].copy()
    outside["x"][5] = 128
    with pytest.raises(ValueError, match="'x'"):
        tracker.process(outside)
    back = EVENTS[half : half + 10].copy()
    back["t"][7] = back["t"][6] - 1
    with pytest.raises(ValueError, match="event 7 .* comes before"):
        tracker.process(back)
    with pytest.raises(ValueError, match="event 0 .* comes before"):
        tracker.process(EVENTS[:10])
    with pytest.raises(ValueError, match="t_end_us must be >="):
        tracker.process(EVENTS[half : half + 10], int(EVENTS["t"][half + 9]) - 1)
    with pytest.raises(ValueError, match="EVENT_DTYPE"):
        tracker.process(np.zeros(3, dtype=[("t", "<i8"), ("x", "<u2"), ("y", "<u2")]))
    _same(tracker.process(empty_events(), int(EVENTS["t"][half - 1])), before)
    after = tracker.process(EVENTS[half:], int(EVENTS["t"][-1]))
    _same(after, EventTracker(None, DVS128).process(EVENTS, int(EVENTS["t"][-1])))


def test_small_sensor_and_reset():
    sensor = SensorSize(32, 24)
    events = np.zeros(3, dtype=EVENT_DTYPE)
    events["t"], events["x"], events["y"] = [10, 20, 30], [31, 5, 5], [23, 5, 6]
    tracker = EventTracker(None, sensor)
    assert tracker.process(events).clusters.size == 2 and tracker.next_id == 2
    tracker.reset()
    r = tracker.process(events[:1], 40)
    assert r.clusters["id"].tolist() == [2] and r.tracked_id == -1  # ids go on; one event is not supported
    assert EventTracker(None, sensor).process(empty_events()).t_us == 0
