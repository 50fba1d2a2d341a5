"""Each source's axis confidence (evservo/axis.py) against the analytic moments of synthetic clusters:
the AVF of a moving two-tone object, the event tracker on static event clouds, the frame camera's
blob. An isotropic cluster gives about 0, a long thin one about 1, and in between 1 − (W/L)² or the
AVF's two-group formula."""

from __future__ import annotations

import math

import numpy as np
import pytest
from synthetic import TwoToneObject, stream

from evservo.control.classical import classical_features
from evservo.events import DVS128, EVENT_DTYPE, packets_by_time
from evservo.pipeline import (
    ClassifyConfig,
    EventPipeline,
    EventTracker,
    FeatureConfig,
    FilterConfig,
    PipelineConfig,
)
from evservo.pipeline.features import avf_axis_confidence

CENTRE_PX = np.array([63.5, 63.5])


def _group_sums(points):
    x, y = points[:, 0], points[:, 1]
    return [len(x), x.sum(), y.sum(), (x * x).sum(), (x * y).sum(), (y * y).sum()]


def test_avf_confidence_from_group_sums_is_the_two_group_formula():
    """Two lines of length w across the axis, d apart: A_along = d²/4, A_across = w²/12."""
    w, d = 12.0, 20.0
    t = np.linspace(-w / 2, w / 2, 2001)
    front = np.column_stack((np.full_like(t, d / 2), t))
    back = np.column_stack((np.full_like(t, -d / 2), t))
    sums = np.array([_group_sums(front), _group_sums(back)])
    var = np.var(t)  # the discrete line's variance (→ w²/12)
    assert avf_axis_confidence((d / 2, 0.0), (-d / 2, 0.0), sums) == pytest.approx(1 - var / (d * d / 4), abs=1e-12)
    # the same turned by 50°: the confidence does not depend on the direction
    c, s = math.cos(0.87), math.sin(0.87)
    R = np.array([[c, -s], [s, c]])
    sums_r = np.array([_group_sums(front @ R.T), _group_sums(back @ R.T)])
    p1, p2 = R @ np.array([d / 2, 0.0]), R @ np.array([-d / 2, 0.0])
    assert avf_axis_confidence(p1, p2, sums_r) == pytest.approx(1 - var / (d * d / 4), abs=1e-9)
    # lines longer than √3 d: the spread across the axis exceeds the separation along it → 0
    wide = np.linspace(-30, 30, 2001)
    sums_w = np.array([_group_sums(np.column_stack((np.full_like(wide, s), wide))) for s in (d / 2, -d / 2)])
    assert avf_axis_confidence((d / 2, 0.0), (-d / 2, 0.0), sums_w) == 0.0


def test_avf_confidence_equals_the_moments_of_the_pooled_points_built_with_numpy():
    """The float-by-float formula against numpy on random groups: A = ¼ d dᵀ + ½ (C₁ + C₂) with numpy's
    covariances and outer product, c = 1 − wᵀAw / uᵀAu clipped to [0, 1]; most cases fall inside (0, 1)."""
    rng = np.random.default_rng(7)
    inside = 0
    for _ in range(300):
        p1 = rng.uniform(10, 118, 2)
        p2 = p1 + rng.normal(0, 8, 2)
        groups = [rng.normal(0, rng.uniform(0.5, 6), (int(rng.integers(2, 60)), 2)) + c for c in (p1, p2)]
        m = (p1 + p2) / 2
        A = sum(0.5 * np.cov((g - g.mean(0) + c - m).T, bias=True) for g, c in zip(groups, (p1, p2)))
        A = A + 0.25 * np.outer(p1 - p2, p1 - p2)
        u = (p1 - p2) / np.linalg.norm(p1 - p2)
        w = np.array([-u[1], u[0]])
        expected = min(1.0, max(0.0, 1.0 - max(w @ A @ w, 0.0) / (u @ A @ u)))
        inside += 0.0 < expected < 1.0
        got = avf_axis_confidence(p1, p2, np.array([_group_sums(g) for g in groups]))
        assert got == pytest.approx(expected, abs=1e-9)
    assert inside > 150  # not a test of the clipping alone


def _avf_results(length, width, heading, speed=250.0, t_end_us=320_000):
    u = np.array([math.cos(heading), math.sin(heading)])
    obj = TwoToneObject(tuple(CENTRE_PX - 40 * u), heading, speed, length, width)
    cfg = PipelineConfig(
        filter=FilterConfig(kind="none"), classify=ClassifyConfig(int(obj.dt_us / 3), int(obj.dt_us * 3))
    )
    pipe = EventPipeline(cfg)
    ev = stream(obj.events(DVS128, t_end_us), seed=1)
    out = [pipe.process(p, t_end_us=(i + 1) * 1000) for i, p in enumerate(packets_by_time(ev, 1000, start_us=0))]
    return [r.avf for r in out[len(out) // 2 :] if r.avf is not None]


@pytest.mark.parametrize("heading", [0.0, 0.7, 2.5])
@pytest.mark.parametrize(("length", "width"), [(32.0, 16.0), (48.0, 6.0)])
def test_avf_confidence_of_a_moving_two_tone_object(length, width, heading):
    """In the feature window W the bright/dark line sweeps a strip vW long and `width` wide (ON→OFF),
    the back edge another L/2 behind it (OFF→ON): d = L/2, each group's variance (vW)²/12 along and
    w²/12 across, so c = 1 − (w²/12) / (L²/16 + (vW)²/12). Pixel centres add about 1/12 px² to each
    variance and the strips' ends are cut at pixel rows: tolerance 0.05."""
    vw = 250.0 * FeatureConfig().window_us * 1e-6
    expected = 1.0 - (width**2 / 12) / (length**2 / 16 + vw**2 / 12)
    avfs = _avf_results(length, width, heading)
    assert avfs, "no AVF"
    got = np.array([a.axis_confidence for a in avfs])
    assert np.all(np.abs(got - expected) < 0.05), (expected, got.min(), got.max())


def test_avf_of_a_wide_object_has_no_confident_axis():
    """16 px long, 40 px wide moving along its short side: lines 40 px long, 8 px apart → c = 0."""
    avfs = _avf_results(16.0, 40.0, 0.3)
    assert avfs and max(a.axis_confidence for a in avfs) == 0.0


def _cloud(length, width, angle, n=60_000, duration_us=400_000, seed=0):
    """Events at uniform random points of a static length × width rectangle turned by ``angle``."""
    rng = np.random.default_rng(seed)
    a, b = rng.uniform(-length / 2, length / 2, n), rng.uniform(-width / 2, width / 2, n)
    c, s = math.cos(angle), math.sin(angle)
    x, y = CENTRE_PX[0] + c * a - s * b, CENTRE_PX[1] + s * a + c * b
    ev = np.zeros(n, dtype=EVENT_DTYPE)
    ev["t"] = np.sort(rng.integers(0, duration_us, n))
    ev["x"], ev["y"] = np.rint(x).astype(np.uint16), np.rint(y).astype(np.uint16)
    ev["p"] = rng.integers(0, 2, n)
    return ev


@pytest.mark.parametrize("angle", [0.0, 0.5, 2.0])
@pytest.mark.parametrize(("length", "width"), [(24.0, 24.0), (36.0, 24.0), (40.0, 6.0)])
def test_tracker_confidence_of_a_static_event_cloud(length, width, angle):
    """A uniform rectangle's moments are L²/12 and W²/12 (+1/12 px² each from rounding to pixels):
    c = 1 − (W² + 1)/(L² + 1). The tracker's moments are exponential averages over τ_pos = 25 ms
    (~3700 events here): sampling error of the ratio a few %, tolerance 0.06."""
    tracker = EventTracker(None, DVS128)
    result = tracker.process(_cloud(length, width, angle), 400_000)
    assert result.axis_confidence is not None
    expected = 1.0 - (width**2 + 1) / (length**2 + 1)
    assert result.axis_confidence == pytest.approx(expected, abs=0.06)
    assert result.as_avf().axis_confidence == result.axis_confidence


def _image(length, width, angle=0.0):
    """A white rectangle on a mid-grey 128 × 128 RGB image, its pixels those whose centre lies inside."""
    yy, xx = np.mgrid[0:128, 0:128].astype(float)
    c, s = math.cos(angle), math.sin(angle)
    a = c * (xx - CENTRE_PX[0]) + s * (yy - CENTRE_PX[1])
    b = -s * (xx - CENTRE_PX[0]) + c * (yy - CENTRE_PX[1])
    inside = (np.abs(a) < length / 2) & (np.abs(b) < width / 2)
    img = np.full((128, 128, 3), 128, dtype=np.uint8)
    img[inside] = 255
    return img, inside


@pytest.mark.parametrize(("length", "width", "angle"), [(20, 20, 0.0), (36, 24, 0.0), (40, 6, 0.0), (36, 24, 0.6)])
def test_classical_confidence_is_the_blobs_elongation(length, width, angle):
    """Against the moments of the mask computed here with numpy (an n-pixel run has variance (n² − 1)/12:
    1 − (W² − 1)/(L² − 1) for an axis-aligned blob, 0 for a square)."""
    img, inside = _image(length, width, angle)
    feats = classical_features(img)
    rows, cols = np.nonzero(inside)
    C = np.cov(np.stack((cols, rows)).astype(float), bias=True)
    w = np.linalg.eigvalsh(C)
    assert feats.axis_confidence == pytest.approx(1 - w[0] / w[1], abs=1e-9)
    if angle == 0.0:
        assert feats.axis_confidence == pytest.approx(1 - (width**2 - 1) / (length**2 - 1), abs=1e-9)
