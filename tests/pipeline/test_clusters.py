"""Clusters per class (paper eqs. 2–4): following moving objects, bookkeeping properties,
the label map, merging, expiry and the slot limit."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from synthetic import TwoToneObject, stream

from evservo.events import DVS128, SensorSize, packets_by_time
from evservo.pipeline import (
    BAND,
    FAST,
    ClassifyConfig,
    ClusterConfig,
    ClusterTracker,
    EventPipeline,
    FilterConfig,
    PipelineConfig,
)
from evservo.pipeline.transitions import TRANSITION_DTYPE


def _transitions(rows) -> tuple[np.ndarray, np.ndarray]:
    """rows of (t, x, y, dp, class) → transitions, classes."""
    tr = np.zeros(len(rows), dtype=TRANSITION_DTYPE)
    cls = np.zeros(len(rows), dtype=np.uint8)
    if rows:
        t, x, y, dp, c = (np.array(v) for v in zip(*rows))
        tr["t"], tr["x"], tr["y"], tr["dp"], cls[:] = t, x, y, dp, c
    return tr, cls


def test_each_class_cluster_follows_its_object():
    """Objects at v and 3v split by a τ between their Δt; each class holds one cluster whose
    centre tracks its object. The geometry gives the centroid of the object's transitions
    (half-way between the bright/dark line and the back edge, L/4 behind the centre); the
    running mean with weight 1/memory lags it by (memory − 1) · v / R px, R = 2 · rows · v
    transitions per second (two lines sweeping ``rows`` = 16 pixel rows), i.e. (memory − 1) / 32 px."""
    slow = TwoToneObject((-5.0, 31.5), 0.0, speed_px_s=150.0, length_px=30.0)
    fast = TwoToneObject((-70.0, 95.5), 0.0, speed_px_s=450.0, length_px=30.0)
    ev = stream(slow.events(DVS128, 420_000), fast.events(DVS128, 420_000), seed=3)
    memory = 100
    cfg = PipelineConfig(
        filter=FilterConfig(kind="none"),
        classify=ClassifyConfig(int(np.sqrt(slow.dt_us * fast.dt_us)), 1_000_000),
        cluster=ClusterConfig(memory=memory, eps_us=100_000),
    )
    pipe = EventPipeline(cfg)
    lag_px = (memory - 1) / 32
    checked = 0
    for i, packet in enumerate(packets_by_time(ev, 1000, start_us=0)):
        res = pipe.process(packet, t_end_us=(i + 1) * 1000)
        if res.t_us < 250_000 or res.t_us % 10_000:
            continue  # both objects wholly in view and their means settled from 250 ms on
        for obj, cls in ((slow, BAND), (fast, FAST)):
            live = res.clusters[res.clusters["cls"] == cls]
            assert live.size == 1
            want = obj.centre_px(res.t_us) - (obj.length_px / 4 + lag_px) * obj.direction
            assert np.hypot(live["x"][0] - want[0], live["y"][0] - want[1]) < 2.0
            checked += 1
    assert checked == 2 * 18  # 250, 260, …, 420 ms


rows_strategy = st.lists(
    st.tuples(
        st.integers(0, 3000), st.integers(0, 31), st.integers(0, 31), st.sampled_from([-1, 1]), st.integers(0, 2)
    ),
    max_size=150,
)


@settings(max_examples=60, deadline=None)
@given(
    rows=rows_strategy, eps=st.integers(1, 5000), r=st.floats(0.5, 40.0), cuts=st.lists(st.integers(0, 150), max_size=4)
)
def test_bookkeeping_adds_up_and_ids_are_unique(rows, eps, r, cuts):
    rows = sorted(rows, key=lambda row: row[0])
    tr, cls = _transitions(rows)
    sensor = SensorSize(32, 32)
    cfg = ClusterConfig(eps_us=eps, r_px=r, lifetime_us=10**9, max_clusters=1024)  # nothing expires or is evicted
    tracker = ClusterTracker(cfg, sensor, member_class=1, member_window_us=1000, window_capacity=4)  # ring grows
    bounds = [0, *sorted(min(c, tr.size) for c in cuts), tr.size]
    ids = np.concatenate([tracker.process(tr[a:b], cls[a:b]) for a, b in zip(bounds[:-1], bounds[1:])])
    live = tracker.live_clusters(3000)

    assert np.all(ids >= 0)
    assert live["count"].sum() == tr.size  # merges add counts, nothing is lost
    for c in range(3):
        mine = live[live["cls"] == c]
        assert mine["count"].sum() == (cls == c).sum()
        assert mine["n_on_off"].sum() == ((cls == c) & (tr["dp"] < 0)).sum()
        assert mine["n_off_on"].sum() == ((cls == c) & (tr["dp"] > 0)).sum()
    assert np.all(live["n_on_off"] + live["n_off_on"] == live["count"])
    assert np.unique(live["id"]).size == live.size and np.all(np.diff(live["id"]) > 0)
    _, first = np.unique(ids, return_index=True)
    assert np.all(np.diff(ids[np.sort(first)]) > 0)  # new ids appear in increasing order
    assert ids.max(initial=-1) < tracker.next_id
    for i in np.unique(ids):
        assert np.unique(cls[ids == i]).size == 1  # an id never spans two classes
    # label map: the id given to the last transition of each class at each pixel
    want = np.full((3, 32, 32), -1, dtype=np.int32)
    for c, y, x, i in zip(cls.tolist(), tr["y"].tolist(), tr["x"].tolist(), ids.tolist()):
        want[c, y, x] = i  # later transitions overwrite earlier ones
    assert np.array_equal(tracker.label_map, want)
    # members of the member class (1) in the window t > 3000 − 1000, whatever merged with what
    tracker.advance(3000)
    assert tracker.window_members().count.sum() == ((cls == 1) & (tr["t"] > 2000)).sum()
    # the same stream in one packet gives the same ids and clusters
    whole = ClusterTracker(cfg, sensor, member_class=1, member_window_us=10**6)
    assert np.array_equal(whole.process(tr, cls), ids)
    assert np.array_equal(whole.live_clusters(3000), live)
    # with every member in the window, each class-1 cluster's member histograms hold all its members
    members = whole.window_members()
    for slot in np.flatnonzero(members.ids >= 0):
        row = live[live["id"] == members.ids[slot]]
        assert members.count[slot] == row["count"][0]
        assert members.hist_x[slot, 0].sum() == members.hist_y[slot, 0].sum() == row["n_on_off"][0]
        assert members.hist_x[slot, 1].sum() == members.hist_y[slot, 1].sum() == row["n_off_on"][0]


def test_join_and_running_mean_follow_equations_2_to_4():
    cfg = ClusterConfig(eps_us=1000, r_px=5.0, lifetime_us=10**6, memory=1000)
    tracker = ClusterTracker(cfg, SensorSize(64, 64))
    tr, cls = _transitions(
        [
            (0, 10, 10, -1, 1),
            (100, 12, 10, 1, 1),
            (200, 14, 13, 1, 1),  # within r and ε: joins
            (300, 30, 10, -1, 1),  # 16 px away: new cluster
            (5000, 13, 11, 1, 1),
        ]
    )  # near the first but 4.9 ms after its mean time: new cluster
    ids = tracker.process(tr, cls)
    assert ids.tolist() == [0, 0, 0, 1, 2]
    first = tracker.live_clusters(5000)[0]
    assert first["count"] == 3 and first["n_on_off"] == 1 and first["n_off_on"] == 2
    assert (first["t_mean_us"], first["x"], first["y"]) == pytest.approx((100.0, 12.0, 11.0))


def test_distance_is_euclidean_not_squared():
    tracker = ClusterTracker(ClusterConfig(eps_us=1000, r_px=5.0, memory=1000), SensorSize(64, 64))
    tr, cls = _transitions([(0, 10, 10, 1, 0), (1, 14, 12, 1, 0), (2, 30, 30, 1, 0), (3, 33, 34, 1, 0)])
    # (14, 12) is 4.47 px from (10, 10): joins; (33, 34) is exactly 5 px from (30, 30): not < r
    assert tracker.process(tr, cls).tolist() == [0, 0, 1, 2]


def test_clusters_that_come_close_merge_into_the_older_id():
    tracker = ClusterTracker(ClusterConfig(eps_us=10_000, r_px=10.0, memory=1000), SensorSize(64, 64))
    # a cluster at x = 10, a second one 11 px away; transitions at x = 19 join the second (nearer,
    # then by the label map) and pull its centre to 20, then 19.67: within r of the first
    tr, cls = _transitions([(0, 10, 20, -1, 1), (1, 21, 20, 1, 1), (2, 19, 20, 1, 1), (3, 19, 20, 1, 1)])
    ids = tracker.process(tr, cls)
    assert ids.tolist() == [0, 1, 1, 0]  # the transition that caused the merge reports the survivor
    live = tracker.live_clusters(10)
    assert live.size == 1 and live["id"][0] == 0 and live["count"][0] == 4
    assert live["x"][0] == pytest.approx(tr["x"].astype(float).mean())  # count-weighted merge of plain means
    assert (live["n_on_off"][0], live["n_off_on"][0]) == (1, 3)


def test_expired_clusters_are_not_joined_and_ids_are_never_reused():
    tracker = ClusterTracker(ClusterConfig(eps_us=10**6, r_px=10.0, lifetime_us=1000), SensorSize(64, 64))
    tr, cls = _transitions([(0, 10, 10, 1, 2), (500, 11, 10, 1, 2), (1600, 11, 11, 1, 2)])
    assert tracker.process(tr[:2], cls[:2]).tolist() == [0, 0]
    assert tracker.live_clusters(1500).size == 1 and tracker.live_clusters(1501).size == 0
    assert tracker.process(tr[2:], cls[2:]).tolist() == [1]
    tracker.reset()
    assert tracker.process(tr[:1], cls[:1]).tolist() == [2]


def test_a_full_class_reuses_the_least_recently_updated_slot():
    tracker = ClusterTracker(ClusterConfig(eps_us=10**6, r_px=3.0, max_clusters=2), SensorSize(64, 64))
    tr, cls = _transitions([(0, 5, 5, 1, 0), (1, 30, 5, 1, 0), (2, 5, 6, 1, 0), (3, 50, 50, 1, 0)])
    assert tracker.process(tr, cls).tolist() == [0, 1, 0, 2]
    assert tracker.live_clusters(3)["id"].tolist() == [0, 2]  # id 1 was the least recently updated


@pytest.mark.parametrize(
    "field, value, name",
    [("eps_us", 0, "eps_us"), ("eps_us", -5, "eps_us"), ("r_px", 0.0, "r_px"), ("r_px", -1.0, "r_px")],
)
def test_bad_tolerances_are_refused(field, value, name):
    with pytest.raises(ValueError, match=name):
        ClusterConfig(**{field: value})


def test_standalone_use_checks_its_input():
    tracker = ClusterTracker(ClusterConfig(), SensorSize(8, 8))
    tr, cls = _transitions([(0, 1, 1, 1, 1), (5, 2, 2, 1, 1)])
    with pytest.raises(ValueError, match="classes must be 0, 1 or 2"):
        tracker.process(tr, np.array([1, 3], dtype=np.uint8))
    with pytest.raises(ValueError, match="uint8"):
        tracker.process(tr, cls.astype(np.int64))
    with pytest.raises(ValueError, match="TRANSITION_DTYPE"):
        tracker.process(np.zeros(2, dtype=np.int64), cls)
    bad = tr.copy()
    bad["y"][1] = 8
    with pytest.raises(ValueError, match="y in 0..7"):
        tracker.process(bad, cls)
    with pytest.raises(ValueError, match="sorted"):
        tracker.process(tr[::-1].copy(), cls)
