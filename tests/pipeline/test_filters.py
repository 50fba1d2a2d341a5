"""Noise filters: agreement with dv-processing on the real DVS128 recording, a plain-Python
reference of the background-activity rule, a numpy reference of the windowed median,
packet-boundary independence, and analytic cases."""

from __future__ import annotations

import dataclasses
import datetime
import functools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from evservo.events import DVS128, EVENT_DTYPE, SensorSize, concatenate, make_events, packets_by_time, split_at
from evservo.io import read_aedat2
from evservo.pipeline.config import FilterConfig
from evservo.pipeline.filters import (
    BackgroundActivityFilter,
    MedianFilter,
    PassThroughFilter,
    background_activity_filter,
    make_filter,
    median_filter,
)

dv = pytest.importorskip("dv_processing")

# dv-processing's kept counts on the short recording, from ../shared/data/dvs128/README.md
README_DV_KEPT = {1: 70_109, 2: 97_939, 5: 118_777, 10: 122_664}


@functools.lru_cache(maxsize=2)
def _recording(path):
    return read_aedat2(path)


def dv_filter(events, sensor_size, correlation_time_us):
    """Run dv-processing's BackgroundActivityNoiseFilter over ``events``; return its output as EVENT_DTYPE."""
    store = dv.EventStore()
    for t, x, y, p in zip(events["t"].tolist(), events["x"].tolist(), events["y"].tolist(), events["p"].tolist()):
        store.push_back(t, x, y, bool(p))
    f = dv.noise.BackgroundActivityNoiseFilter(
        (sensor_size.width, sensor_size.height),
        backgroundActivityDuration=datetime.timedelta(microseconds=correlation_time_us),
    )
    f.accept(store)
    out = f.generateEvents().numpy()
    return make_events(out["timestamp"], out["x"], out["y"], out["polarity"].astype(np.int8), sensor_size)


def event_keys(events):
    """One int64 per event (t, y, x, p); unique within the recordings used here."""
    return (events["t"] << 16) | (events["y"].astype(np.int64) << 8) | (events["x"].astype(np.int64) << 1) | events["p"]


def is_subsequence(out, source):
    """``out`` is ``source`` with some events removed, order kept."""
    ks, ko = event_keys(source).tolist(), event_keys(out).tolist()
    it = iter(ks)
    return all(k in it for k in ko)


def reference_background_activity(events, sensor_size, correlation_time_us):
    """Plain-Python statement of the rule: supported by one of 8 neighbours within the correlation time."""
    last = {}
    keep = []
    for t, x, y in zip(events["t"].tolist(), events["x"].tolist(), events["y"].tolist()):
        neighbours = [(x + dx, y + dy) for dx in (-1, 0, 1) for dy in (-1, 0, 1) if (dx, dy) != (0, 0)]
        keep.append(any(t - last[n] < correlation_time_us for n in neighbours if n in last))
        last[(x, y)] = t
    return events[np.array(keep, dtype=bool)]


def random_stream(rng, n, sensor_size, mean_gap_us, t0_us=1_000_000):
    t = t0_us + np.cumsum(rng.integers(0, 2 * mean_gap_us + 1, n))
    return make_events(
        t,
        rng.integers(0, sensor_size.width, n),
        rng.integers(0, sensor_size.height, n),
        rng.integers(0, 2, n),
        sensor_size,
    )


# ---------------------------------------------------------------- background activity vs dv-processing


@pytest.mark.parametrize("ms", [1, 2, 5, 10])
def test_background_activity_agrees_with_dv_on_real_recording(short_recording, ms):
    ev = _recording(short_recording)
    assert np.unique(event_keys(ev)).size == ev.size  # keys identify events, so sets of keys are sets of events
    theirs = dv_filter(ev, DVS128, ms * 1000)
    ours = background_activity_filter(ev, DVS128, ms * 1000)
    a, b = event_keys(ours), event_keys(theirs)
    jaccard = np.intersect1d(a, b).size / np.union1d(a, b).size
    print(
        f"\nBA {ms} ms: ours kept {ours.size}, dv kept {theirs.size} "
        f"(README {README_DV_KEPT[ms]}), Jaccard {jaccard:.6f}"
    )
    assert theirs.size == README_DV_KEPT[ms]
    # Same deterministic rule and the recording starts at 113 s (far from dv's zero-initialised
    # time map), so the kept sets are expected to be identical, not just close.
    assert jaccard == 1.0
    np.testing.assert_array_equal(ours, theirs)


@pytest.mark.parametrize(
    "seed, size, gap_us, corr_us",
    [(0, SensorSize(16, 12), 40, 1000), (1, SensorSize(5, 7), 300, 700), (2, SensorSize(128, 128), 3, 2000)],
)
def test_background_activity_agrees_with_dv_on_dense_random_streams(seed, size, gap_us, corr_us):
    """Small sensors make most events border events: checks edge handling against dv."""
    ev = random_stream(np.random.default_rng(seed), 20_000, size, gap_us)
    theirs = dv_filter(ev, size, corr_us)
    ours = background_activity_filter(ev, size, corr_us)
    assert 0 < ours.size < ev.size
    np.testing.assert_array_equal(ours, theirs)


def test_only_known_difference_from_dv_is_its_zero_initialised_time_map():
    """dv-processing's time map starts at 0 µs: near t = 0 every pixel looks as if it had just fired."""
    ev = make_events([100, 5000], [10, 50], [10, 50], [1, 1], DVS128)  # two isolated events
    assert dv_filter(ev, DVS128, 1000)["t"].tolist() == [100]  # dv keeps the one within 1 ms of its zero clock
    assert background_activity_filter(ev, DVS128, 1000).size == 0


# ---------------------------------------------------------------- background activity: analytic and properties


def test_background_activity_analytic_cases():
    ev = make_events(
        t=[1000, 1500, 3000, 3400, 10_000, 10_500, 20_000, 20_999, 30_000, 31_000, 40_000, 40_100],
        x=[10, 11, 50, 50, 70, 72, 0, 1, 90, 91, 127, 0],
        y=[10, 10, 50, 50, 70, 70, 0, 1, 90, 90, 5, 6],
        p=[1, 0, 1, 1, 0, 0, 1, 1, 1, 1, 1, 1],
        sensor_size=DVS128,
    )
    out = background_activity_filter(ev, DVS128, 1000)
    # kept: the second of the adjacent pair (any polarity), the diagonal corner neighbour within 999 µs;
    # removed: isolated firsts, the same pixel again, a pixel two columns away, a gap of exactly
    # the correlation time, and the row-wrap "neighbour" (127, 5) -> (0, 6).
    assert out["t"].tolist() == [1500, 20_999]


def test_background_activity_error_leaves_state_unchanged():
    f = BackgroundActivityFilter(DVS128, 1000)
    f.process(make_events([5000], [3], [3], [1], DVS128))
    with pytest.raises(ValueError, match="earlier than the one before"):
        f.process(make_events([4000], [4], [3], [1], DVS128))
    with pytest.raises(ValueError, match="'x' must be in 0..15"):
        BackgroundActivityFilter(SensorSize(16, 16), 1000).process(make_events([1], [20], [3], [1], DVS128))
    assert f.process(make_events([5500], [4], [3], [1], DVS128)).size == 1


@pytest.mark.parametrize("bad", [0, -5, 1.5, "2000", True])
def test_background_activity_rejects_bad_correlation_time(bad):
    with pytest.raises(ValueError, match="correlation_time_us must be a whole number of µs > 0"):
        BackgroundActivityFilter(DVS128, bad)


events_strategy = st.integers(0, 400).flatmap(
    lambda n: st.tuples(
        st.lists(st.integers(0, 3000), min_size=n, max_size=n),
        st.lists(st.integers(0, 7), min_size=n, max_size=n),
        st.lists(st.integers(0, 5), min_size=n, max_size=n),
        st.lists(st.integers(0, 1), min_size=n, max_size=n),
        st.lists(st.integers(0, n), max_size=8),
    )
)


def _build(draw):
    gaps, xs, ys, ps, cuts = draw
    size = SensorSize(8, 6)
    return make_events(np.cumsum(gaps, dtype=np.int64), xs, ys, ps, size), size, sorted(cuts)


@settings(max_examples=60, deadline=None)
@given(events_strategy, st.integers(1, 5000))
def test_background_activity_properties(draw, corr_us):
    ev, size, cuts = _build(draw)
    whole = background_activity_filter(ev, size, corr_us)
    np.testing.assert_array_equal(whole, reference_background_activity(ev, size, corr_us))
    assert is_subsequence(whole, ev) and np.all(np.diff(whole["t"]) >= 0)
    f = BackgroundActivityFilter(size, corr_us)
    np.testing.assert_array_equal(concatenate(f.process(p) for p in split_at(ev, cuts)), whole)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_background_activity_packet_independence_on_real_recording(short_recording, seed):
    ev = _recording(short_recording)
    cuts = np.sort(np.random.default_rng(seed).integers(0, ev.size, 500))
    f = BackgroundActivityFilter(DVS128, 2000)
    np.testing.assert_array_equal(
        concatenate(f.process(p) for p in split_at(ev, cuts)), background_activity_filter(ev, DVS128, 2000)
    )


# ---------------------------------------------------------------- median filter


def reference_median(events, sensor_size, window_us, kernel_px):
    """numpy statement of the paper's filter: median of each window's count image, edge-replicated border."""
    keep = np.zeros(events.size, dtype=bool)
    window = events["t"] // window_us
    half = kernel_px // 2
    for k in np.unique(window):
        sel = np.flatnonzero(window == k)
        counts = np.zeros(sensor_size.shape, dtype=np.int64)
        np.add.at(counts, (events["y"][sel], events["x"][sel]), 1)
        padded = np.pad(counts, half, mode="edge")
        patches = np.lib.stride_tricks.sliding_window_view(padded, (kernel_px, kernel_px))
        med = np.median(patches.reshape(*sensor_size.shape, -1), axis=-1)
        keep[sel] = med[events["y"][sel], events["x"][sel]] > 0
    return events[keep]


def test_median_removes_isolated_pixels_and_keeps_a_solid_blob():
    ys, xs = np.mgrid[40:50, 60:72]  # a 12 × 10 blob, every pixel fires twice in the window
    blob_x, blob_y = np.tile(xs.ravel(), 2), np.tile(ys.ravel(), 2)
    noise_x, noise_y = np.array([5, 100, 20, 127]), np.array([5, 100, 90, 0])  # isolated, corner included
    x, y = np.concatenate((blob_x, noise_x)), np.concatenate((blob_y, noise_y))
    t = 10_000 + np.arange(x.size) * 3  # all inside the window [10 ms, 15 ms)
    order = np.random.default_rng(0).permutation(x.size)
    ev = make_events(t, x[order], y[order], np.ones(x.size, dtype=np.int8), DVS128)
    out = median_filter(ev, DVS128, 5000, 3)
    kept = set(zip(out["x"].tolist(), out["y"].tolist()))
    corners = {(60, 40), (71, 40), (60, 49), (71, 49)}  # a corner sees 4 of 9 active pixels: median 0
    assert kept == set(zip(xs.ravel().tolist(), ys.ravel().tolist())) - corners
    assert out.size == 2 * (120 - 4)


@pytest.mark.parametrize("kernel_px", [3, 5])
def test_median_agrees_with_numpy_reference_on_real_recording(short_recording, kernel_px):
    ev = _recording(short_recording)[:40_000]
    ours = median_filter(ev, DVS128, 5000, kernel_px)
    theirs = reference_median(ev, DVS128, 5000, kernel_px)
    print(f"\nmedian {kernel_px}x{kernel_px}, 5 ms: kept {ours.size} of {ev.size}")
    assert 0 < ours.size < ev.size
    np.testing.assert_array_equal(ours, theirs)


@settings(max_examples=40, deadline=None)
@given(events_strategy, st.integers(50, 2000), st.sampled_from([3, 5]), st.booleans())
def test_median_properties_and_packet_independence(draw, window_us, kernel_px, use_now):
    ev, size, cuts = _build(draw)
    whole = median_filter(ev, size, window_us, kernel_px)
    np.testing.assert_array_equal(whole, reference_median(ev, size, window_us, kernel_px))
    assert is_subsequence(whole, ev)
    f = MedianFilter(size, window_us, kernel_px)
    parts = []
    packets = split_at(ev, cuts)
    for i, p in enumerate(packets):
        # the promise now_us makes: no later packet holds an earlier event. A cut may fall between events
        # of one timestamp, so it is the next packet's first time when that is sooner than last + 1.
        later = [int(q["t"][0]) for q in packets[i + 1 :] if q.size]
        now = min([int(p["t"][-1]) + 1, *later[:1]]) if (use_now and p.size) else None
        out = f.process(p, now_us=now)
        if now is not None:  # every complete window is out: nothing before its end waits
            assert f._pending.size == 0 or f._pending["t"][0] >= now // window_us * window_us
        parts.append(out)
    parts.append(f.flush())
    np.testing.assert_array_equal(concatenate(parts), whole)


def test_median_emits_a_window_when_it_completes():
    ys, xs = np.mgrid[5:8, 5:8]  # a 3 × 3 block: the centre (9 of 9) and edge middles (6 of 9) survive, corners (4) not
    ev = make_events(
        list(range(1000, 1009)) + [6000], xs.ravel().tolist() + [50], ys.ravel().tolist() + [50], [1] * 10, DVS128
    )
    f = MedianFilter(DVS128, 5000, 3)
    assert f.process(ev[:9]).size == 0  # window [0, 5 ms) still open
    out = f.process(ev[:0], now_us=5000)  # the caller says the stream is complete up to 5 ms: out it comes
    assert sorted(zip(out["x"].tolist(), out["y"].tolist())) == [(5, 6), (6, 5), (6, 6), (6, 7), (7, 6)]
    assert f.process(ev[9:]).size == 0 and f.flush().size == 0  # the lone event of the next window
    with pytest.raises(ValueError, match="already emitted"):
        f.process(make_events([7000], [1], [1], [1], DVS128))


def test_median_rejects_bad_parameters():
    with pytest.raises(ValueError, match="kernel_px must be 3 or 5"):
        MedianFilter(DVS128, 5000, 4)
    with pytest.raises(ValueError, match="window_us must be a whole number of µs > 0"):
        MedianFilter(DVS128, 0, 3)


# ---------------------------------------------------------------- make_filter and the pass-through


def test_make_filter_builds_each_kind():
    assert isinstance(
        make_filter(FilterConfig(kind="background_activity", correlation_time_us=1500), DVS128),
        BackgroundActivityFilter,
    )
    med = make_filter(FilterConfig(kind="median", median_window_us=4000, median_kernel_px=5), DVS128)
    assert isinstance(med, MedianFilter) and (med.window_us, med.kernel_px, med.delay_us) == (4000, 5, 4000)
    none = make_filter(FilterConfig(kind="none"), DVS128)
    ev = make_events([1, 2], [3, 4], [5, 6], [1, 0], DVS128)
    assert isinstance(none, PassThroughFilter) and none.process(ev) is ev and none.flush().dtype == EVENT_DTYPE


def test_make_filter_rejects_bad_kind():
    with pytest.raises(ValueError, match="FilterConfig.kind must be one of"):
        FilterConfig(kind="gaussian")
    forged = FilterConfig()
    object.__setattr__(forged, "kind", "gaussian")  # what a config built around the validation would hold
    with pytest.raises(
        ValueError,
        match=r"FilterConfig.kind must be one of \('background_activity', 'median', 'none'\), got 'gaussian'",
    ):
        make_filter(forged, DVS128)
    with pytest.raises(ValueError, match="needs an evservo.pipeline.config.FilterConfig"):
        make_filter(dataclasses.asdict(FilterConfig()), DVS128)


def test_filters_in_real_packets(short_recording):
    """1 ms packets of the real recording through each configured filter equal one whole call."""
    ev = _recording(short_recording)[:20_000]
    for kind in ("background_activity", "median", "none"):
        cfg = FilterConfig(kind=kind)
        f = make_filter(cfg, DVS128)
        streamed = concatenate([f.process(p) for p in packets_by_time(ev, 1000)] + [f.flush()])
        g = make_filter(cfg, DVS128)
        np.testing.assert_array_equal(streamed, concatenate([g.process(ev), g.flush()]))
