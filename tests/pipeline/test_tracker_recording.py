"""The event tracker on the real DVS128 recording of a hand-moved pen (``DVS128-2017-03-21-short.aedat``).

The recording (``tests/recording_windows.py``): the pen (a vertical bar about 70 px long) is swept right to
left from about 1.9 s and left to right from about 3.7 s. The tracker runs as the loop would run it: 1 ms
packets, the background-activity filter at its default correlation time, the tracker on the filtered events.
The reference is the raw events alone (no pipeline): their rate and their centroid, as ``tests/runs/test_replay.py``
uses them for the AVF (``judge_windows`` there: moving 100 ms windows hold at least 50× the median count,
quiet ones and the two before them at most 3×).

Measured: 1436 packet ends are busy (1278 of them with the pen clear of the edges), all tracked but 14
(5.657–5.670 s, where a motion starts: a supported cluster 4–17 ms old, not yet the 25 ms a cluster lives
before it is tracked, ``TrackerConfig.tracked_min_age_taus``; with 0, the old rule, all 1436); one id per
sweep; the mean tracked x per moving window is within 3.4 px of the raw mean x, except where the pen enters
(windows 19, 20: 8.6, 5.2 px) and leaves (window 44: 5.6 px); the mean x velocity per window is −242 to +220
px/s, against −247 to +231 px/s for the raw centroid's motion from the window before (it lags by up to 40 px/s
while the sweeps accelerate); no supported cluster at any of the 3000 packet ends of the quiet windows. Where
the pen leaves the view the reported centre runs past the last event column by up to about v·τ_pos ≈ 3 px (the
velocity extrapolates, see ``tracker.py``).
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import SHORT_RECORDING
from recording_windows import WINDOW_US, judge_windows

from evservo.events import packets_by_time
from evservo.io import open_events
from evservo.pipeline import EventTracker, FilterConfig, TrackerConfig
from evservo.pipeline.filters import BackgroundActivityFilter

PACKET_US = 1000
RATE_WINDOW_US = 10_000


@pytest.fixture(scope="module")
def pen():
    """(raw events, first event time µs, one TrackerResult per 1 ms packet end, sensor size)."""
    if not SHORT_RECORDING.is_file():
        pytest.skip(f"real DVS128 recording not found at {SHORT_RECORDING} (../shared/data/dvs128 is absent)")
    source = open_events(SHORT_RECORDING)
    events = source.read()
    t0 = int(events["t"][0])
    noise_filter = BackgroundActivityFilter(source.sensor_size, FilterConfig().correlation_time_us)
    tracker = EventTracker(None, source.sensor_size)
    results = [
        tracker.process(noise_filter.process(p), t0 + (k + 1) * PACKET_US)
        for k, p in enumerate(packets_by_time(events, PACKET_US, t0))
    ]
    return events, t0, results, source.sensor_size


def _window_of(result, t0: int) -> int:
    return (result.t_us - 1 - t0) // WINDOW_US


def test_a_cluster_is_tracked_wherever_the_raw_rate_is_far_above_background(pen):
    """At every packet end whose last 10 ms hold as many raw events as a moving window's 10 ms (50× background),
    a cluster is tracked, or a supported one is there that is still younger than the age a cluster needs to be
    tracked; when those raw events' 5–95 % box keeps off the sensor's edges (the pen in view, its centroid a
    fair reference), the tracked centre lies inside it."""
    events, t0, results, sensor = pen
    counts = np.bincount((events["t"] - t0) // WINDOW_US)
    busy = 50 * np.median(counts) * RATE_WINDOW_US / WINDOW_US
    cfg = TrackerConfig()
    min_age_us = cfg.tracked_min_age_taus * cfg.position_tau_us
    t = events["t"]
    judged = boxed = young = 0
    for r in results:
        recent = events[np.searchsorted(t, r.t_us - RATE_WINDOW_US) : np.searchsorted(t, r.t_us)]
        if recent.size < busy:
            continue
        judged += 1
        if r.centre_px is None:
            supported = r.clusters[r.clusters["supported"]]
            assert supported.size and np.all(supported["age_us"] < min_age_us), (
                f"{r.t_us - t0} µs: {recent.size} raw events in 10 ms, no tracked cluster and none too young"
            )
            young += 1
            continue
        (x0, x1), (y0, y1) = np.percentile(recent["x"], [5, 95]), np.percentile(recent["y"], [5, 95])
        if x0 <= 0 or y0 <= 0 or x1 >= sensor.width - 1 or y1 >= sensor.height - 1:
            continue
        boxed += 1
        x, y = r.centre_px
        assert x0 <= x <= x1 and y0 <= y <= y1, f"{r.t_us - t0} µs: centre {x:.0f},{y:.0f} off the pen"
    assert judged > 1000 and boxed > 800  # the two sweeps, about 0.7 s each
    assert young <= 25  # one motion's start (14 measured): untracked for at most the 25 ms of its birth


def test_nothing_is_supported_in_quiet_windows(pen):
    events, t0, results, _ = pen
    _, quiet = judge_windows(events)
    quiet = set(quiet.tolist())
    in_quiet = [r for r in results if _window_of(r, t0) in quiet]
    assert len(in_quiet) == 100 * len(quiet)
    assert not any(r.clusters["supported"].any() for r in in_quiet)
    assert all(r.centre_px is None and r.points_px is None for r in in_quiet)


def test_the_track_follows_both_sweeps_with_one_id_each(pen):
    """Per sweep (its moving windows): one tracked id; the window-mean tracked x correlates with the raw mean x
    and moves the same way; from the sweep's second window on, the mean x velocity has the sign of the raw
    centroid's motion from the window before."""
    events, t0, results, _ = pen
    moving, _ = judge_windows(events)
    k = (events["t"] - t0) // WINDOW_US
    ids = []
    for sweep in (moving[moving < 30], moving[moving > 30]):
        raw_x = np.array([events["x"][k == w].mean() for w in sweep])
        tracked = [[r for r in results if _window_of(r, t0) == w and r.centre_px is not None] for w in sweep]
        track_x = np.array([np.mean([r.centre_px[0] for r in rs]) for rs in tracked])
        assert np.corrcoef(raw_x, track_x)[0, 1] > 0.95
        assert np.sign(track_x[-1] - track_x[0]) == np.sign(raw_x[-1] - raw_x[0]) != 0
        sweep_ids = {r.tracked_id for rs in tracked for r in rs}
        assert len(sweep_ids) == 1, f"windows {sweep.tolist()}: the tracked cluster changed: {sweep_ids}"
        ids.append(sweep_ids.pop())
        for w, rs, moved in zip(sweep[1:], tracked[1:], np.diff(raw_x)):
            vx = np.mean([r.velocity_px_s[0] for r in rs])
            assert np.sign(vx) == np.sign(moved), (
                f"window {w}: mean vx {vx:.0f} px/s, raw centroid moved {moved:.1f} px"
            )
    assert ids[0] != ids[1]  # the pen left the view between the sweeps: a new cluster
