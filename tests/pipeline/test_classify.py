"""Speed classes (paper eq. 1) and the rolling Δt histogram (τ_b, flatness)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from synthetic import TwoToneObject, stream

from evservo.events import DVS128
from evservo.pipeline import (
    BAND,
    FAST,
    SLOW,
    ClassifyConfig,
    DtHistogram,
    HistogramConfig,
    TransitionDetector,
    class_counts,
    classify,
    classify_with_counts,
    histogram_edges_us,
)
from evservo.pipeline.transitions import TRANSITION_DTYPE


@settings(max_examples=100, deadline=None)
@given(
    dt=st.lists(st.integers(0, 5_000_000), max_size=200),
    tau1=st.integers(1, 2_000_000),
    gap=st.integers(1, 2_000_000),
)
def test_classes_partition_the_transitions(dt, tau1, gap):
    cfg = ClassifyConfig(tau1_us=tau1, tau2_us=tau1 + gap)
    dt = np.array(dt, dtype=np.int64)
    classes = classify(dt, cfg)
    assert classes.dtype == np.uint8 and classes.shape == dt.shape
    in_fast, in_band, in_slow = dt < tau1, (dt >= tau1) & (dt <= tau1 + gap), dt > tau1 + gap
    assert np.all(in_fast.astype(int) + in_band + in_slow == 1)  # the rule itself is a partition
    assert np.array_equal(classes == FAST, in_fast)
    assert np.array_equal(classes == BAND, in_band)
    assert np.array_equal(classes == SLOW, in_slow)
    counts = class_counts(classes)
    fused, fused_counts = classify_with_counts(dt, cfg)
    assert np.array_equal(fused, classes) and np.array_equal(fused_counts, counts)
    assert counts.sum() == dt.size
    assert counts.tolist() == [int(in_fast.sum()), int(in_band.sum()), int(in_slow.sum())]


def test_band_edges_are_inclusive():
    cfg = ClassifyConfig(tau1_us=1000, tau2_us=2000)
    assert classify(np.array([999, 1000, 2000, 2001]), cfg).tolist() == [FAST, BAND, BAND, SLOW]


@pytest.mark.parametrize("tau1, tau2", [(2000, 2000), (3000, 2000), (0, 10), (-5, 10)])
def test_bad_thresholds_are_refused(tau1, tau2):
    with pytest.raises(ValueError, match="tau1_us"):
        ClassifyConfig(tau1_us=tau1, tau2_us=tau2)


def test_two_speeds_three_times_apart_fall_in_different_classes():
    """Objects at v and 3v (same length) show Δt = L/2v and L/6v; a τ between splits them."""
    slow = TwoToneObject((-20.0, 31.5), 0.0, speed_px_s=150.0, length_px=30.0)
    fast = TwoToneObject((-20.0, 95.5), 0.0, speed_px_s=450.0, length_px=30.0)
    ev = stream(slow.events(DVS128, 500_000), fast.events(DVS128, 500_000), seed=3)
    tr = TransitionDetector(DVS128).process(ev)
    tau_between = np.sqrt(slow.dt_us * fast.dt_us)
    classes = classify(tr["dt"], ClassifyConfig(tau1_us=int(tau_between), tau2_us=10 * int(slow.dt_us)))
    in_slow_lane = tr["y"] < 64
    assert in_slow_lane.sum() > 500 and (~in_slow_lane).sum() > 500
    assert np.all(classes[in_slow_lane] == BAND)
    assert np.all(classes[~in_slow_lane] == FAST)


# -- histogram -------------------------------------------------------------------------


def _transitions(t, dt) -> np.ndarray:
    tr = np.zeros(len(t), dtype=TRANSITION_DTYPE)
    tr["t"], tr["dt"] = t, dt
    return tr


def test_rolling_window_matches_numpy_histogram():
    cfg = HistogramConfig(window_us=50_000, bins=24, min_dt_us=100, max_dt_us=1_000_000, min_count=1)
    rng = np.random.default_rng(4)
    t = np.sort(rng.integers(0, 400_000, 3000))
    dt = np.rint(10 ** rng.uniform(1.5, 6.5, t.size)).astype(np.int64)  # partly out of range on purpose
    tr = _transitions(t, dt)
    hist = DtHistogram(cfg, capacity=64)  # small: exercises the growth of the ring buffer
    edges = histogram_edges_us(cfg)
    for now in range(10_000, 400_001, 10_000):
        snap = hist.update(tr[(t > now - 10_000) & (t <= now)], now)
        inside = (t > now - cfg.window_us) & (t <= now)
        want, _ = np.histogram(dt[inside], bins=edges)
        assert snap.counts.tolist() == want.tolist()


def test_dominant_transition_time_of_one_moving_object():
    obj = TwoToneObject((-20.0, 63.5), 0.0, speed_px_s=200.0, length_px=30.0)  # Δt = 75 ms
    tr = TransitionDetector(DVS128).process(stream(obj.events(DVS128, 400_000)))
    cfg = HistogramConfig()
    hist = DtHistogram(cfg)
    snap = hist.update(tr, 400_000)
    assert not snap.flat and not hist.flat and hist.dominant_dt_us == snap.tau_b_us
    half_bin = 0.5 * np.log(cfg.max_dt_us / cfg.min_dt_us) / cfg.bins
    assert abs(np.log(snap.tau_b_us / obj.dt_us)) <= half_bin + 1e-9


def test_spread_or_sparse_histograms_are_flat_and_a_single_peak_is_not():
    cfg = HistogramConfig(
        window_us=1_000_000, bins=40, min_dt_us=100, max_dt_us=1_000_000, min_count=30, peak_ratio=3.0
    )
    edges = histogram_edges_us(cfg)
    centres = np.sqrt(edges[:-1] * edges[1:])
    spread = np.repeat(centres, 5)  # homogeneous: 5 per bin
    snap = DtHistogram(cfg).update(_transitions(np.zeros(spread.size), spread), 0)
    assert snap.flat and snap.tau_b_us is None
    few = DtHistogram(cfg).update(_transitions(np.zeros(20), np.full(20, 5000)), 0)
    assert few.flat  # below min_count
    one_bin = DtHistogram(cfg).update(_transitions(np.zeros(60), np.full(60, centres[17])), 0)
    assert not one_bin.flat and one_bin.tau_b_us == pytest.approx(centres[17])


def test_window_empties_after_the_transitions_age_out():
    cfg = HistogramConfig(window_us=10_000, min_count=1)
    hist = DtHistogram(cfg)
    assert not hist.update(_transitions(np.full(40, 1000), np.full(40, 5000)), 1000).flat
    later = hist.update(_transitions([], []), 11_000)
    assert later.counts.sum() == 0 and later.flat


def test_reconfigure_rebins_the_window():
    a = HistogramConfig(window_us=100_000, bins=12, min_count=1)
    b = HistogramConfig(window_us=100_000, bins=30, min_count=1)
    dt = np.rint(10 ** np.linspace(2.2, 6.4, 500)).astype(np.int64)
    hist = DtHistogram(a)
    hist.update(_transitions(np.zeros(dt.size), dt), 0)
    hist.reconfigure(b)
    snap = hist.update(_transitions([], []), 0)
    want, _ = np.histogram(dt, bins=histogram_edges_us(b))
    assert snap.counts.tolist() == want.tolist()
