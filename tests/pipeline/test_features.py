"""Active visual features: the construction, and P1/P2/centre/orientation against the
geometry of a moving two-tone object for several headings."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from synthetic import TwoToneObject, stream

from evservo.events import DVS128, packets_by_time
from evservo.pipeline import (
    ClassifyConfig,
    ClusterConfig,
    EventPipeline,
    FeatureConfig,
    FilterConfig,
    PipelineConfig,
    avf_from_points,
)

coords = st.floats(-200.0, 200.0, allow_nan=False)


@settings(max_examples=100, deadline=None)
@given(p1=st.tuples(coords, coords), p2=st.tuples(coords, coords))
def test_virtual_points_lie_on_the_perpendicular_bisector(p1, p2):
    p1, p2 = np.array(p1), np.array(p2)
    d = p1 - p2  # the axis points from P2 to P1 (to the front)
    length = np.hypot(*d)
    avf = avf_from_points(p1, p2)
    if length == 0.0:
        assert avf is None
        return
    if length < 1e-6:
        return  # too short to say anything numerically useful
    m = (p1 + p2) / 2
    pts = avf.points_px
    assert pts.shape == (4, 2)
    assert np.allclose(pts[0], p1) and np.allclose(pts[1], p2) and np.allclose(avf.centre_px, m)
    for v in (pts[2], pts[3]):
        assert np.hypot(*(v - m)) == pytest.approx(length / 2, rel=1e-9, abs=1e-9)
        assert abs(np.dot(v - m, d)) <= 1e-9 * max(1.0, length**2)
    assert np.allclose(pts[2] + pts[3], 2 * m)
    assert (
        d[0] * (pts[2] - m)[1] - d[1] * (pts[2] - m)[0] > 0
    )  # V1 is P1 turned by +90° about M (as classical.points_from_axis)
    assert avf.axis_length_px == pytest.approx(length)
    assert avf.orientation_rad == pytest.approx(np.arctan2(d[1], d[0]))


def _run(obj: TwoToneObject, t_end_us: int, feature: FeatureConfig | None = None, seed: int = 1):
    feature = FeatureConfig() if feature is None else feature
    cfg = PipelineConfig(
        filter=FilterConfig(kind="none"),
        classify=ClassifyConfig(int(obj.dt_us / 3), int(obj.dt_us * 3)),
        feature=feature,
    )
    pipe = EventPipeline(cfg)
    ev = stream(obj.events(DVS128, t_end_us), seed=seed)
    return [pipe.process(p, t_end_us=(i + 1) * 1000) for i, p in enumerate(packets_by_time(ev, 1000, start_us=0))]


HEADINGS = [0.0, 0.5, 1.3, 2.5, -2.0, -0.8, np.pi / 2]


@pytest.mark.parametrize("heading", HEADINGS)
def test_avf_follows_the_object(heading):
    """In the last window W the bright/dark line swept the pixels from c − vW to c along the
    heading u (c the centre): their median is c − (vW/2) u = P1; the back edge, L/2 behind, gives
    P2 = c − (L/2 + vW/2) u. Members are pixel centres of a discretised strip, so each median
    is within half a pixel diagonal (0.71 px) of the continuous one: tolerance 1 px per point,
    and atan(2 · 0.71 / (L/2)) for the orientation, which points from P2 to P1, i.e. along the heading."""
    length, speed = 32.0, 250.0
    u = np.array([np.cos(heading), np.sin(heading)])
    obj = TwoToneObject(tuple(np.array([63.5, 63.5]) - 40 * u), heading, speed, length, 16.0)
    window_px = speed * FeatureConfig().window_us * 1e-6
    results = _run(obj, 320_000)
    checked = 0
    for res in results[200::40]:  # from 200 ms: the window is full and both groups in view
        c = obj.centre_px(res.t_us)
        p1 = c - (window_px / 2) * u
        p2 = c - (length / 2 + window_px / 2) * u
        avf = res.avf
        assert avf is not None and avf.cluster_id == res.tracked_cluster_id
        assert np.hypot(*(avf.points_px[0] - p1)) < 1.0
        assert np.hypot(*(avf.points_px[1] - p2)) < 1.0
        assert np.hypot(*(avf.centre_px - (p1 + p2) / 2)) < 1.0
        err = np.angle(np.exp(1j * (avf.orientation_rad - heading)))
        assert abs(err) < np.arctan(2 * 0.71 / (length / 2))
        assert avf.axis_length_px == pytest.approx(length / 2, abs=1.5)
        assert avf.t_us == res.t_us
        checked += 1
    assert checked == 3


def test_no_avf_without_both_groups():
    """A bright bar (front ON, then OFF) gives ON→OFF transitions only: no OFF→ON group."""
    obj = TwoToneObject((20.0, 63.5), 0.0, 250.0, 32.0, 16.0, edges=(0, 1))
    results = _run(obj, 250_000)
    assert sum(r.transitions.size for r in results) > 300
    assert all(r.avf is None for r in results)
    assert results[-1].tracked_cluster_id >= 0  # the cluster is there, its features are not


def test_no_avf_below_min_per_group():
    obj = TwoToneObject((20.0, 63.5), 0.0, 250.0, 32.0, 16.0)
    res = _run(obj, 250_000, FeatureConfig(min_per_group=5))[-1]
    assert res.avf is not None
    needed = max(res.avf.n_on_off, res.avf.n_off_on) + 1
    assert _run(obj, 250_000, FeatureConfig(min_per_group=needed))[-1].avf is None


def test_the_tracked_cluster_is_kept_while_it_has_members():
    """A narrow object is tracked first; a wider one (5× the members per second) appears later
    in the same class; the narrow one stays tracked while it has members in the window, then
    the wide one takes over. (memory 50: the narrow object's 3000 transitions/s then keep the
    mean time within 50/3000 s = 17 ms < ε of the present, so its cluster lives on.)"""
    narrow = TwoToneObject((20.0, 20.5), 0.0, 250.0, 32.0, 6.0)  # its back edge leaves the sensor at 492 ms
    wide = TwoToneObject((-40.0, 95.5), 0.0, 250.0, 32.0, 30.0, t_start_us=150_000)
    ev = stream(narrow.events(DVS128, 700_000), wide.events(DVS128, 700_000), seed=5)
    cfg = PipelineConfig(
        filter=FilterConfig(kind="none"), classify=ClassifyConfig(20_000, 200_000), cluster=ClusterConfig(memory=50)
    )
    pipe = EventPipeline(cfg)
    tracked_y = {}
    for i, p in enumerate(packets_by_time(ev, 1000, start_us=0)):
        res = pipe.process(p, t_end_us=(i + 1) * 1000)
        if res.t_us % 50_000 == 0:
            row = res.clusters[res.clusters["id"] == res.tracked_cluster_id]
            tracked_y[res.t_us] = (float(row["y"][0]) if row.size else None, res.avf)
    for t in (100_000, 200_000, 300_000, 400_000, 450_000):
        y, avf = tracked_y[t]
        assert y == pytest.approx(20.5, abs=1.0), t  # the narrow one, although the wide one is bigger
        assert avf is not None
    for t in (600_000, 650_000):
        y, avf = tracked_y[t]
        assert y == pytest.approx(95.5, abs=1.0), t
        assert avf is not None and avf.centre_px[1] == pytest.approx(95.5, abs=1.0)
