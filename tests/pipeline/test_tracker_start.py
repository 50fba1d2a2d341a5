"""The event tracker at a sudden start: the tracked cluster is one whose centre averages the object's
events, not the first edge to fire (issue 18, item 3; ``TrackerConfig.tracked_min_age_taus``).

Analytic case (tests/synthetic.py, nothing of the tracker): a two-tone object (length 32 px, width
16 px, one event per edge per pixel crossed) rests, then moves along +x at 100 px/s. Its back edge
lies 0.05 px short of a column of pixel centres and its middle line and front edge 0.5 px short of
theirs, so the back edge fires first, 4.5 ms (0.45 px of travel) before the others, as the dark side
of the robot's trailing edge does in the simulated DVS. With one event per edge per crossing, the
object's event centroid is its centre (the edges at −L/2, 0, +L/2 weigh alike). Under the old rule
(tracked from the event that makes a cluster supported) the first tracked centre is the back edge,
L/2 = 16 px behind the centre; tracked from one position time constant (25 ms: the object has crossed
2.5 px, each edge fired in three columns) it lies within ``CENTRE_TOL_PX`` of the centre. Measured: the
old rule's first tracked centre 16.5 px behind the centre, 1 ms after the onset; the default's 0.31 px
ahead of it, 26 ms after the onset (the cluster 25.5 ms old). The age does not make a centre unbiased
where the object has crossed less than about a pixel in it (an edge then weighs by the phase of its
pixels): this case moves 2.5 px in 25 ms.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from synthetic import TwoToneObject, noise_events, stream

from evservo.events import DVS128
from evservo.pipeline import EventTracker, TrackerConfig

LENGTH_PX, WIDTH_PX, SPEED_PX_S = 32.0, 16.0, 100.0
ONSET_US = 20_000
CENTRE_Y_PX = 63.5
BACK_EDGE_X_PX = 44.95
"""0.05 px short of the column x = 45: the back edge's first crossing comes first."""
LEAD_SHIFT_PX = 0.45
"""The middle line and front edge are this much further from their next column (0.5 px short of it)."""
CENTRE_TOL_PX = 1.5
"""How far the first tracked centre may lie from the object's centre: the lag of a centre whose
velocity is not yet learned, about v × the events' mean age (100 px/s × ~10 ms = 1 px), and a half pixel."""


def sudden_start_events(duration_us: int) -> tuple[np.ndarray, callable]:
    """The object's events (back edge first) and its true centre x(t) (px)."""
    centre_x0 = BACK_EDGE_X_PX + LENGTH_PX / 2 + LEAD_SHIFT_PX  # the middle line, 0.5 px short of x = 61
    back = TwoToneObject(
        (centre_x0 - LEAD_SHIFT_PX, CENTRE_Y_PX), 0.0, SPEED_PX_S, LENGTH_PX, WIDTH_PX, ONSET_US, 1, edges=(2,)
    )
    lead = TwoToneObject((centre_x0, CENTRE_Y_PX), 0.0, SPEED_PX_S, LENGTH_PX, WIDTH_PX, ONSET_US, 1, edges=(0, 1))
    events = stream(back.events(DVS128, duration_us), lead.events(DVS128, duration_us), seed=5)

    def centre_x(t_us: int) -> float:
        return float(lead.centre_px(t_us)[0])

    return events, centre_x


def first_tracked(events: np.ndarray, duration_us: int, config: TrackerConfig):
    """The first 1 ms packet end with a tracked cluster: (its result, the cluster's row)."""
    tracker = EventTracker(config, DVS128)
    cuts = np.searchsorted(events["t"], np.arange(1000, duration_us + 1, 1000), side="right")
    start = 0
    for k, stop in enumerate(cuts):
        r = tracker.process(events[start:stop], (k + 1) * 1000)
        start = stop
        if r.centre_px is not None:
            return r, r.clusters[r.clusters["id"] == r.tracked_id][0]
    raise AssertionError("no cluster was ever tracked")


def test_the_back_edge_fires_first_in_the_analytic_case():
    events, _ = sudden_start_events(60_000)
    first = events[:10]
    assert np.all(first["x"] == 45) and np.all(first["t"] < ONSET_US + 1000)  # 0.05 px at 100 px/s: 0.5 ms
    assert events["t"][events["x"] != 45].min() >= ONSET_US + 4500  # the others 0.45 px later


def test_old_rule_tracks_the_back_edge_first():
    """Tracked at first support (the rule before issue 18's fix): the centre is the back edge's column."""
    events, centre_x = sudden_start_events(60_000)
    r, cluster = first_tracked(events, 60_000, TrackerConfig(tracked_min_age_taus=0.0))
    assert r.t_us < ONSET_US + 2000  # ten events of one column, within the first 2 ms
    assert r.centre_px[0] == pytest.approx(45.0, abs=0.5)
    assert centre_x(r.t_us) - r.centre_px[0] > 0.9 * LENGTH_PX / 2  # 16 px behind: the servo's error has the wrong sign


def test_default_rule_tracks_a_centre_that_averages_the_whole_object():
    events, centre_x = sudden_start_events(120_000)
    cfg = TrackerConfig()
    r, cluster = first_tracked(events, 120_000, cfg)
    assert cluster["age_us"] >= cfg.tracked_min_age_taus * cfg.position_tau_us
    assert r.t_us <= ONSET_US + cfg.position_tau_us + 2000  # support within 1 ms of the onset, then one τ_pos
    assert abs(r.centre_px[0] - centre_x(r.t_us)) <= CENTRE_TOL_PX
    assert abs(r.centre_px[1] - CENTRE_Y_PX) <= CENTRE_TOL_PX


PROPS = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@PROPS
@given(
    st.floats(0.0, 3.0),
    st.integers(5_000, 60_000),
    st.floats(0.0, 2 * math.pi),
    st.floats(30.0, 300.0),
    st.integers(0, 2**16),
)
def test_a_tracked_cluster_is_never_younger_than_the_minimum_age(taus, tau_pos_us, heading, speed, seed):
    """Whatever the stream (an object from rest plus background noise, cut in 1 ms packets), a cluster that
    becomes the tracked one has lived at least ``tracked_min_age_taus`` × ``position_tau_us`` — unless it took
    the id over by a merge with the tracked one (ids follow merges: the old tracked id is then gone)."""
    duration_us = 150_000
    obj = TwoToneObject((63.5, 63.5), heading, speed, LENGTH_PX, WIDTH_PX, 10_000, 2)
    events = stream(obj.events(DVS128, duration_us), noise_events(DVS128, 2.0, 0, duration_us, seed=seed), seed=seed)
    cfg = TrackerConfig(position_tau_us=tau_pos_us, tracked_min_age_taus=taus)
    tracker = EventTracker(cfg, DVS128)
    cuts = np.searchsorted(events["t"], np.arange(1000, duration_us + 1, 1000), side="right")
    start, before, checked = 0, -1, 0
    for k, stop in enumerate(cuts):
        r = tracker.process(events[start:stop], (k + 1) * 1000)
        start = stop
        if r.tracked_id >= 0 and r.tracked_id != before and (before < 0 or before in r.clusters["id"]):
            cluster = r.clusters[r.clusters["id"] == r.tracked_id][0]
            assert cluster["supported"]
            assert cluster["age_us"] >= taus * tau_pos_us - 1e-6, (
                f"cluster {r.tracked_id} tracked at {cluster['age_us']} µs old < {taus * tau_pos_us:.0f} µs"
            )
            checked += 1
        before = r.tracked_id
    assert checked >= 1  # the object is tracked at least once: the check is not empty
