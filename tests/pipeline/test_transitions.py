"""Transitions: against the analytic geometry of a moving two-tone object, a plain-Python
reading of the definition on random and real events, and packet-boundary independence."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from synthetic import TwoToneObject, expected_transitions, stream

from evservo.events import DVS128, EVENT_DTYPE, SensorSize, split_at
from evservo.pipeline.transitions import TRANSITION_DTYPE, TransitionDetector


def reference_transitions(events: np.ndarray) -> list[tuple[int, int, int, int, int]]:
    """The definition, read literally, one event at a time (pure Python, no numba)."""
    runs: dict[tuple[int, int], tuple[int, int]] = {}
    out = []
    for t, x, y, p in zip(events["t"].tolist(), events["x"].tolist(), events["y"].tolist(), events["p"].tolist()):
        run = runs.get((x, y))
        if run is None or run[0] != p:
            if run is not None:
                out.append((t, t - run[1], p - run[0], x, y))
            runs[(x, y)] = (p, t)
    return out


def as_tuples(tr: np.ndarray) -> list[tuple[int, int, int, int, int]]:
    return list(zip(tr["t"].tolist(), tr["dt"].tolist(), tr["dp"].tolist(), tr["x"].tolist(), tr["y"].tolist()))


def test_dtype_is_the_documented_one():
    assert TRANSITION_DTYPE == np.dtype([("t", "<i8"), ("dt", "<i8"), ("dp", "i1"), ("x", "<u2"), ("y", "<u2")])


@pytest.mark.parametrize("heading", [0.0, 0.6, 1.5707963, 2.7, -1.1])
def test_dt_is_half_length_over_speed(heading):
    """Every crossed pixel shows Δt = (L/2)/v; event times are rounded to whole µs, so the
    difference of two of them is within 1 µs of the exact value."""
    u = np.array([np.cos(heading), np.sin(heading)])
    obj = TwoToneObject(
        tuple(np.array([63.5, 63.5]) - 45 * u),
        heading,
        speed_px_s=300.0,
        length_px=30.0,
        width_px=14.0,
        events_per_edge=3,
    )
    t_end = 300_000
    tr = TransitionDetector(DVS128).process(stream(obj.events(DVS128, t_end), seed=2))
    tau, x, y, dp = expected_transitions(obj, DVS128, t_end)
    assert tr.size > 500
    assert tr.size == tau.size
    assert np.all(np.abs(tr["dt"] - obj.dt_us) <= 1.0)
    got = sorted(zip(tr["x"].tolist(), tr["y"].tolist(), tr["dp"].tolist(), tr["t"].tolist()))
    want = sorted(zip(x.tolist(), y.tolist(), dp.tolist(), np.rint(tau).astype(np.int64).tolist()))
    assert [g[:3] for g in got] == [w[:3] for w in want]
    assert max(abs(g[3] - w[3]) for g, w in zip(got, want)) <= 1


def test_dt_scales_inversely_with_speed():
    dts = []
    for speed in (100.0, 300.0):
        obj = TwoToneObject((10.0, 63.5), 0.0, speed, length_px=24.0)
        tr = TransitionDetector(DVS128).process(stream(obj.events(DVS128, 600_000)))
        dts.append(np.median(tr["dt"]))
    assert dts[0] / dts[1] == pytest.approx(3.0, rel=1e-3)


events_strategy = st.lists(
    st.tuples(st.integers(0, 50), st.integers(0, 3), st.integers(0, 2), st.integers(0, 1)), min_size=0, max_size=120
)


def _events(rows) -> np.ndarray:
    ev = np.zeros(len(rows), dtype=EVENT_DTYPE)
    if rows:
        dt, x, y, p = (np.array(c) for c in zip(*rows))
        ev["t"], ev["x"], ev["y"], ev["p"] = np.cumsum(dt), x, y, p
    return ev


@settings(max_examples=60, deadline=None)
@given(rows=events_strategy, cuts=st.lists(st.integers(0, 120), max_size=5))
def test_matches_the_definition_and_ignores_packet_cuts(rows, cuts):
    ev = _events(rows)
    want = reference_transitions(ev)
    det = TransitionDetector(SensorSize(4, 3))
    pieces = split_at(ev, sorted(min(c, ev.size) for c in cuts))
    got = [t for piece in pieces for t in as_tuples(det.process(piece))]
    assert got == want


def test_reset_forgets_runs():
    ev = _events([(0, 1, 1, 1), (10, 1, 1, 0)])
    det = TransitionDetector(SensorSize(4, 3))
    det.process(ev[:1])
    det.reset()
    assert det.process(ev[1:]).size == 0


def test_real_recording_matches_the_definition(short_recording):
    from evservo.io.aedat2 import read_aedat2

    ev = read_aedat2(short_recording)[:40_000]
    det = TransitionDetector(DVS128)
    got = [t for piece in np.array_split(ev, 37) for t in as_tuples(det.process(piece))]
    assert len(got) > 1000
    assert got == reference_transitions(ev)


def test_standalone_use_checks_its_input():
    det = TransitionDetector(SensorSize(4, 3))
    with pytest.raises(ValueError, match="'x'"):
        det.process(_bad_x())
    with pytest.raises(ValueError, match="EVENT_DTYPE"):
        det.process(np.zeros(3, dtype=[("t", "<i8"), ("x", "<u2"), ("y", "<u2"), ("p", "<i2")]))


def _bad_x() -> np.ndarray:
    ev = _events([(0, 1, 1, 1)])
    ev["x"][0] = 4
    return ev
