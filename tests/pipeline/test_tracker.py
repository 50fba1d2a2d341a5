"""The event tracker against analytic event streams (tests/synthetic.py): one object's centre,
velocity, orientation and axis length; two objects passing and moving apart; the tracked cluster's
hysteresis; the support's decay; the AVF's four-point construction.

The objects are two-tone rectangles of length L = 32 px and width 16 px (the size of the mobile
robot's top in the DVS, about 38 px long seen from 0.54 m), one event per edge crossing, which
start moving at t = 0 (the sudden start) with their path centred on the sensor. Their events lie
on three lines across the heading (front edge, bright/dark line, back edge, at +L/2, 0, −L/2), so
their centroid is the object's centre and their variance along the heading is L²/6, which makes
the axis length 2·sqrt(3·L²/6) = √2·L. Velocity settles with the α-β loop's time constants (τ_pos
25 ms, τ_v 100 ms, critically damped): SETTLE_S = 0.35 s (3.5 τ_v) is when the checks start.
Measured after it (heading 0°, 30°, 135°, −100° at 150, 120, 200, 100 px/s): centre error ≤ 0.08, 0.23, 0.56,
0.31 px, velocity error ≤ 1.1, 2.1, 2.8, 3.4 %, orientation error ≤ 1.1°, axis length 44.6–45.7 px against
45.25; with filtered noise 0.33 px and 5.2 %; two objects passing 0.06 px, moving apart 0.62 px.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from synthetic import TwoToneObject, noise_events, stream

from evservo.events import DVS128, empty_events, packets_by_time
from evservo.pipeline import EventTracker, TrackerConfig, avf_from_points
from evservo.pipeline.filters import background_activity_filter

SETTLE_S = 0.35
LENGTH_PX, WIDTH_PX = 32.0, 16.0
CENTRE_PX = np.array([63.5, 63.5])


def track(events: np.ndarray, t_end_us: int, config: TrackerConfig | None = None, packet_us: int = 1000):
    """Feed 1 ms packets from t = 0; returns (results, number of events processed up to each result)."""
    tracker = EventTracker(config, DVS128)
    results, done = [], []
    cuts = np.searchsorted(events["t"], np.arange(packet_us, t_end_us + 1, packet_us), side="left")
    start = 0
    for k, stop in enumerate(cuts):
        results.append(tracker.process(events[start:stop], (k + 1) * packet_us))
        done.append(int(stop))
        start = stop
    return results, np.array(done)


def crossing_object(heading_deg: float, speed_px_s: float, duration_us: int, **kw) -> TwoToneObject:
    """An object whose path over ``duration_us`` is centred on the sensor centre."""
    u = np.array([math.cos(math.radians(heading_deg)), math.sin(math.radians(heading_deg))])
    start = CENTRE_PX - u * speed_px_s * duration_us * 1e-6 / 2
    return TwoToneObject(tuple(start), math.radians(heading_deg), speed_px_s, LENGTH_PX, WIDTH_PX, 0, 1, **kw)


def angle_error_rad(a: float, b: float) -> float:
    return abs((a - b + math.pi) % (2 * math.pi) - math.pi)


def _check_follows(obj: TwoToneObject, results, done, n_settle: int, velocity_tolerance: float = 0.05) -> dict:
    """Assert the tracked cluster follows ``obj`` at every packet end after the first ``n_settle`` events;
    return the worst errors (centre px, velocity relative, orientation °)."""
    v_true = obj.speed_px_s * obj.direction
    worst = dict(centre_px=0.0, velocity=0.0, orientation_deg=0.0)
    for r, n in zip(results, done):
        if n < n_settle:
            continue
        assert r.centre_px is not None, f"no tracked cluster at {r.t_us} µs"
        centre_error = float(np.hypot(*(r.centre_px - obj.centre_px(r.t_us))))
        velocity_error = float(np.hypot(*(r.velocity_px_s - v_true)) / obj.speed_px_s)
        orientation_error = math.degrees(angle_error_rad(r.orientation_rad, obj.heading_rad))
        assert centre_error <= 1.0, f"{r.t_us} µs: centre {r.centre_px} is {centre_error:.2f} px off"
        assert velocity_error <= velocity_tolerance, (
            f"{r.t_us} µs: velocity {r.velocity_px_s} is {velocity_error:.1%} off {v_true}"
        )
        assert orientation_error <= 2.0, f"{r.t_us} µs: orientation {math.degrees(r.orientation_rad):.1f}° is off"
        assert r.axis_length_px == pytest.approx(math.sqrt(2) * LENGTH_PX, rel=0.03)
        for key, value in zip(worst, (centre_error, velocity_error, orientation_error)):
            worst[key] = max(worst[key], value)
    return worst


@pytest.mark.parametrize("heading_deg, speed_px_s", [(0, 150), (30, 120), (135, 200), (-100, 100)])
def test_one_object_centre_velocity_orientation(heading_deg, speed_px_s):
    duration_us = 600_000
    obj = crossing_object(heading_deg, speed_px_s, duration_us)
    events = stream(obj.events(DVS128, duration_us), seed=1)
    results, done = track(events, duration_us)
    n_settle = int(np.searchsorted(events["t"], SETTLE_S * 1e6))
    _check_follows(obj, results, done, n_settle)
    ids = {r.tracked_id for r, n in zip(results, done) if n >= n_settle}
    assert len(ids) == 1, f"the tracked id changed: {ids}"
    late = [r for r, n in zip(results, done) if n >= n_settle]
    assert all(int(r.clusters["supported"].sum()) == 1 for r in late)


def test_one_object_in_filtered_background_noise():
    """0.2 Hz/px of background activity (as in the real recordings), the background-activity filter at 10 ms
    (one edge step of the object takes 1 / 120 s = 8.3 ms), then the tracker: one supported cluster, the centre
    within 1 px. The velocity bound is 10 %, not 5 %: about 1 % of the events the cluster claims are noise that
    passed the filter, anywhere in its claim ellipse, and each kicks the velocity by about α·r / τ_v =
    (1 / 144)·20 px / 0.1 s ≈ 1.4 px/s (1.2 %) at this object's 5.7 k events/s; 5.2 % was measured at 0.40 s."""
    duration_us = 600_000
    obj = crossing_object(30, 120, duration_us)
    raw = stream(obj.events(DVS128, duration_us), noise_events(DVS128, 0.2, 0, duration_us, seed=3), seed=2)
    events = background_activity_filter(raw, DVS128, 10_000)
    results, done = track(events, duration_us)
    n_settle = int(np.searchsorted(events["t"], SETTLE_S * 1e6))
    _check_follows(obj, results, done, n_settle, velocity_tolerance=0.10)
    assert all(int(r.clusters["supported"].sum()) == 1 for r, n in zip(results, done) if n >= n_settle)


def _nearest_supported_ids(objects, results, t_from_us: int):
    """Per object, per packet end after ``t_from_us``: (id of the nearest supported cluster, its distance px)."""
    out = {i: [] for i in range(len(objects))}
    for r in results:
        if r.t_us < t_from_us:
            continue
        sup = r.clusters[r.clusters["supported"]]
        assert sup.size == len(objects), f"{r.t_us} µs: {sup.size} supported clusters for {len(objects)} objects"
        for i, obj in enumerate(objects):
            c = obj.centre_px(r.t_us)
            d = np.hypot(sup["x"] - c[0], sup["y"] - c[1])
            out[i].append((int(sup["id"][np.argmin(d)]), float(d.min())))
    return out


def test_two_objects_passing_keep_their_identities():
    """Opposite headings on parallel tracks 20 px apart (a 4 px gap): their claim ellipses (16 px across) and
    bounding circles (45 px) overlap as they pass, at t = 0.46 s. Each keeps one cluster, the two ids differ."""
    duration_us = 800_000
    a = TwoToneObject((18.0, 53.5), 0.0, 100.0, LENGTH_PX, WIDTH_PX, 0, 1)
    b = TwoToneObject((110.0, 73.5), math.pi, 100.0, LENGTH_PX, WIDTH_PX, 0, 1)
    results, _ = track(stream(a.events(DVS128, duration_us), b.events(DVS128, duration_us), seed=4), duration_us)
    nearest = _nearest_supported_ids((a, b), results, int(SETTLE_S * 1e6))
    ids = [{i for i, _ in nearest[k]} for k in (0, 1)]
    assert len(ids[0]) == len(ids[1]) == 1 and ids[0] != ids[1], f"identities swapped or lost: {ids}"
    worst = [max(d for _, d in nearest[k]) for k in (0, 1)]
    assert max(worst) <= 1.0, f"worst distance to the object's centre {worst} px"
    tracked = {r.tracked_id for r in results if r.t_us >= SETTLE_S * 1e6}
    assert len(tracked) == 1, f"the tracked cluster flickered between {tracked}"


def test_two_objects_moving_apart_stay_two():
    """Objects of L = 24 px, 64 px apart on a line at 20° (a 40 px gap), both starting at t = 0 and moving apart
    along it at 50 px/s. Their claim ellipses (2·sqrt(3·24²/6) = 34 px along) overlap, but neither centre lies
    in the other's. Two clusters from 50 ms on, one each, distinct ids, each within 1 px after settling.
    (Measured: started 56 px apart or closer, the first clusters claim events of both and become one, which does
    not split, as in jAER. At 20° the edges cross pixel centres one by one; on the diagonal the generator fires
    whole pixel diagonals at the same µs.)"""
    duration_us = 400_000
    heading = math.radians(20)
    u = np.array([math.cos(heading), math.sin(heading)])
    a = TwoToneObject(tuple(CENTRE_PX - 32 * u), heading + math.pi, 50.0, 24.0, WIDTH_PX, 0, 1)
    b = TwoToneObject(tuple(CENTRE_PX + 32 * u), heading, 50.0, 24.0, WIDTH_PX, 0, 1)
    results, _ = track(stream(a.events(DVS128, duration_us), b.events(DVS128, duration_us), seed=5), duration_us)
    early = _nearest_supported_ids((a, b), results, 50_000)
    ids = [{i for i, _ in early[k]} for k in (0, 1)]
    assert len(ids[0]) == len(ids[1]) == 1 and ids[0] != ids[1], f"identities swapped or lost: {ids}"
    late = _nearest_supported_ids((a, b), results, int(SETTLE_S * 1e6))
    assert max(d for k in (0, 1) for _, d in late[k]) <= 1.0


@pytest.mark.parametrize("width_ratio, switches", [(1.25, False), (2.5, True)])
def test_tracked_cluster_switches_only_past_the_ratio(width_ratio, switches):
    """Object A alone for 0.2 s, then B (width ×1.25 or ×2.5, so that many more events) starts: with
    ``switch_ratio`` 1.5 the tracked cluster stays on A against 1.25× the support and goes to B against 2.5×."""
    duration_us = 500_000
    a = TwoToneObject((20.0, 30.5), 0.0, 120.0, LENGTH_PX, WIDTH_PX, 0, 1)
    b = TwoToneObject((20.0, 90.5), 0.0, 120.0, LENGTH_PX, WIDTH_PX * width_ratio, 200_000, 1)
    results, _ = track(stream(a.events(DVS128, duration_us), b.events(DVS128, duration_us), seed=6), duration_us)
    before = {r.tracked_id for r in results if 50_000 <= r.t_us < 200_000}
    assert len(before) == 1
    final = results[-1]
    ids_by_object = {}
    for name, obj in (("a", a), ("b", b)):
        c = obj.centre_px(final.t_us)
        ids_by_object[name] = int(
            final.clusters["id"][np.argmin(np.hypot(final.clusters["x"] - c[0], final.clusters["y"] - c[1]))]
        )
    assert before == {ids_by_object["a"]}
    assert final.tracked_id == (ids_by_object["b"] if switches else ids_by_object["a"])
    after = [r.tracked_id for r in results if r.t_us >= 200_000]
    assert sum(x != y for x, y in zip(after, after[1:])) == (1 if switches else 0)  # no flicker


def test_support_decays_and_the_track_ends_when_events_stop():
    """After the last event the reported support is s0·exp(−Δt / support_tau_us); the tracked cluster is reported
    until the support falls below the threshold, and the cluster until it falls below ``expire_support``."""
    cfg = TrackerConfig()
    obj = crossing_object(0, 150, 300_000)
    events = stream(obj.events(DVS128, 300_000), seed=7)
    tracker = EventTracker(cfg, DVS128)
    t0 = int(events["t"][-1])
    s0 = float(tracker.process(events, t0).clusters["support"].max())
    t_unsupported = t0 + cfg.support_tau_us * math.log(s0 / cfg.support_threshold)
    t_expired = t0 + cfg.support_tau_us * math.log(s0 / cfg.expire_support)
    for dt_us in (1_000, 10_000, 25_000):
        r = tracker.process(empty_events(), t0 + dt_us)
        assert r.clusters["support"].max() == pytest.approx(s0 * math.exp(-dt_us / cfg.support_tau_us), rel=1e-9)
    assert tracker.process(empty_events(), int(t_unsupported) - 1).centre_px is not None
    late = tracker.process(empty_events(), int(t_unsupported) + 2)
    assert late.centre_px is None and late.tracked_id == -1 and late.points_px is None and late.clusters.size == 1
    assert tracker.process(empty_events(), int(t_expired) + 2).clusters.size == 0


def test_points_are_the_avf_construction():
    """P1, P2 on the major axis at ±a from M, V1, V2 from avf_from_points; orientation and length as the AVF's."""
    obj = crossing_object(30, 120, 400_000)
    events = stream(obj.events(DVS128, 400_000), seed=8)
    r = EventTracker(None, DVS128).process(events, 400_000)
    avf = avf_from_points(r.points_px[0], r.points_px[1])
    np.testing.assert_allclose(r.points_px, avf.points_px, atol=1e-12)
    np.testing.assert_allclose(r.centre_px, avf.centre_px, atol=1e-12)
    assert r.orientation_rad == pytest.approx(avf.orientation_rad, abs=1e-12)
    assert r.axis_length_px == pytest.approx(avf.axis_length_px, rel=1e-12)
    row = r.clusters[r.clusters["id"] == r.tracked_id][0]
    assert r.axis_length_px == pytest.approx(2 * row["half_length_px"], rel=1e-12)
    assert r.as_avf().points_px.tolist() == avf.points_px.tolist() and r.as_avf().cluster_id == r.tracked_id
    assert r.feature_vector_px.shape == (8,)
    with pytest.raises(ValueError):
        r.points_px[0, 0] = 0.0  # read-only: results are frozen


def test_real_packets_cut_by_time_give_the_same_state():
    """packets_by_time with a 1 ms and a 7 ms period end in the same state (the hypothesis test cuts anywhere)."""
    obj = crossing_object(135, 200, 200_000)
    events = stream(obj.events(DVS128, 200_000), noise_events(DVS128, 0.2, 0, 200_000, seed=9), seed=9)
    finals = []
    for period in (1000, 7000):
        tracker = EventTracker(None, DVS128)
        for p in packets_by_time(events, period, 0):
            tracker.process(p)
        finals.append(tracker.process(empty_events(), 210_000))
    assert finals[0].clusters.tobytes() == finals[1].clusters.tobytes()
    assert finals[0].points_px.tobytes() == finals[1].points_px.tobytes()
