"""DVS128 model: checked against analytic edges, log-step counts, Poisson statistics and properties."""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from evservo.events import DVS128, SensorSize, validate_events
from evservo.sensor import DVSSensor, SensorConfig, rgb_to_intensity, simulate

QUIET = SensorConfig(threshold_sigma=0.0, noise_rate_hz=0.0, refractory_us=0)
"""No mismatch, no noise, no refractory: the ideal pixel the analytic references describe."""


def bar_frame(t_us: float, size: SensorSize, left0_px: float, width_px: float, speed_px_us: float, dark, bright):
    """A bright vertical bar over a dark field, each pixel the exact area average (pixel x spans x ± 0.5)."""
    left = left0_px + speed_px_us * t_us
    x = np.arange(size.width, dtype=np.float64)
    cover = np.clip(np.minimum(x + 0.5, left + width_px) - np.maximum(x - 0.5, left), 0.0, 1.0)
    return np.broadcast_to(dark + (bright - dark) * cover, size.shape)


def per_pixel_times(events, size: SensorSize, polarity: int) -> dict[tuple[int, int], np.ndarray]:
    sel = events[events["p"] == polarity]
    out: dict[tuple[int, int], list[int]] = {}
    for e in sel:
        out.setdefault((int(e["x"]), int(e["y"])), []).append(int(e["t"]))
    return {k: np.array(v) for k, v in out.items()}


def test_moving_bar_gives_on_at_leading_and_off_at_trailing_edge_at_the_analytic_times():
    size = SensorSize(32, 4)
    dark, bright, width, speed = 0.1, 1.0, 6.0, 0.002  # speed: 2 px/ms
    left0 = -width - 0.5  # the bar starts just left of the image: every pixel starts dark
    period = 100
    cfg = QUIET
    times = range(0, 23_001, period)
    events = simulate(((t, bar_frame(t, size, left0, width, speed, dark, bright)) for t in times), cfg, size, seed=3)
    validate_events(events, size)
    eps, thr = cfg.log_eps, cfg.threshold_on
    n = int(np.floor(np.log((bright + eps) / (dark + eps)) / thr))  # 11 levels between dark and bright
    k = np.arange(1, n + 1)
    # coverage at which the k-th ON level / the k-th OFF level (counted down from the top) is reached
    cover_on = ((dark + eps) * np.exp(k * thr) - (dark + eps)) / (bright - dark)
    cover_off = ((dark + eps) * np.exp((n - k) * thr) - (dark + eps)) / (bright - dark)
    on, off = per_pixel_times(events, size, 1), per_pixel_times(events, size, 0)
    t_end = times[-1]
    # the trailing (left) edge has left pixel x once left0 + speed·t >= x + 0.5
    fully_passed = [x for x in range(size.width) if (x + 0.5 - left0) / speed <= t_end - period]
    assert len(fully_passed) == size.width
    errors = []
    for x in fully_passed:
        # pixel x is covered c when the leading (right) edge stands at x − 0.5 + c, and
        # when the trailing (left) edge stands at x + 0.5 − c  ⇒  the analytic crossing times
        t_on = (x - 0.5 + cover_on - width - left0) / speed
        t_off = (x + 0.5 - cover_off - left0) / speed
        for y in range(size.height):
            got_on = on[(x, y)] - cfg.latency_us
            got_off = off[(x, y)] - cfg.latency_us
            assert got_on.size == n and got_off.size == n, (x, y)
            assert np.all(np.abs(got_on - t_on) <= period), (x, y, got_on - t_on)
            assert np.all(np.abs(got_off - t_off) <= period), (x, y, got_off - t_off)
            assert got_on.max() < got_off.min()
            errors += [np.abs(got_on - t_on), np.abs(got_off - t_off)]
    # interpolated, not stamped at the sample: stamping would be off by half a period on average
    assert np.concatenate(errors).mean() < period / 4
    # nothing fires ahead of the leading edge
    lead = left0 + width + speed * (events["t"] - cfg.latency_us)
    assert np.all(events["x"] - 0.5 <= lead + speed * period)


@pytest.mark.parametrize("thr_on, thr_off", [(0.2, 0.2), (0.15, 0.3)])
def test_event_count_per_pixel_is_log_step_over_threshold(thr_on, thr_off):
    size = SensorSize(40, 30)
    cfg = dataclasses.replace(QUIET, threshold_on=thr_on, threshold_off=thr_off)
    rng = np.random.default_rng(11)
    i0, i1 = rng.uniform(0, 1, size.shape), rng.uniform(0, 1, size.shape)
    step = np.log((i1 + cfg.log_eps) / (i0 + cfg.log_eps))
    expected_on = np.where(step > 0, np.floor(step / thr_on), 0)
    expected_off = np.where(step < 0, np.floor(-step / thr_off), 0)
    events = simulate([(0, i0), (5_000, i1)], cfg, size, seed=0)
    got_on = np.zeros(size.shape)
    got_off = np.zeros(size.shape)
    np.add.at(got_on, (events["y"][events["p"] == 1], events["x"][events["p"] == 1]), 1)
    np.add.at(got_off, (events["y"][events["p"] == 0], events["x"][events["p"] == 0]), 1)
    assert expected_on.sum() + expected_off.sum() > 1000
    np.testing.assert_array_equal(got_on, expected_on)
    np.testing.assert_array_equal(got_off, expected_off)


@pytest.mark.parametrize("thr", [0.07, 0.2, 0.3])
def test_returning_to_the_first_image_gives_back_every_event(thr):
    size = SensorSize(64, 64)
    cfg = dataclasses.replace(QUIET, threshold_on=thr, threshold_off=thr)
    rng = np.random.default_rng(12)
    i0, i1 = rng.uniform(0, 1, size.shape), rng.uniform(0, 1, size.shape)
    events = simulate([(0, i0), (1_000, i1), (2_000, i0)], cfg, size, seed=0)
    there, back = events[events["t"] <= 1_000 + cfg.latency_us], events[events["t"] > 1_000 + cfg.latency_us]
    count = np.zeros((2, 2) + size.shape, np.int64)  # [leg, polarity, y, x]
    for leg, ev in enumerate((there, back)):
        np.add.at(count, (leg, ev["p"].astype(np.int64), ev["y"], ev["x"]), 1)
    assert there.size > 10_000
    # the reference sits an exact multiple of θ above/below the start: going back must emit as many
    np.testing.assert_array_equal(count[0, 1], count[1, 0])
    np.testing.assert_array_equal(count[0, 0], count[1, 1])


def test_mismatch_draws_thresholds_with_the_configured_spread():
    cfg = SensorConfig(threshold_on=0.2, threshold_off=0.3, threshold_sigma=0.02)
    on, off = DVSSensor(cfg, DVS128, seed=5).thresholds
    n = on.size  # sample mean within 5 standard errors, sample sd within 5 % (its standard error is ~0.55 %)
    assert abs(on.mean() - 0.2) < 5 * 0.02 / np.sqrt(n) and abs(off.mean() - 0.3) < 5 * 0.02 / np.sqrt(n)
    assert abs(on.std() / 0.02 - 1) < 0.05 and abs(off.std() / 0.02 - 1) < 0.05
    assert not np.array_equal(on, DVSSensor(cfg, DVS128, seed=6).thresholds[0])


def noisy_bar_run(seed: int, latency_us: int = 15):
    size = SensorSize(48, 16)
    cfg = SensorConfig(noise_rate_hz=20.0, hot_pixel_fraction=0.02, hot_pixel_rate_hz=200.0, latency_us=latency_us)
    frames = ((t, bar_frame(t, size, 2.0, 5.0, 0.003, 0.2, 0.9)) for t in range(0, 10_001, 250))
    return simulate(frames, cfg, size, seed)


def test_same_seed_same_events_bit_for_bit_and_other_seed_other_noise():
    a, b, c = noisy_bar_run(7), noisy_bar_run(7), noisy_bar_run(8)
    assert a.size > 500
    assert a.tobytes() == b.tobytes()
    assert a.size != c.size or a.tobytes() != c.tobytes()


def test_latency_shifts_every_event_by_a_constant():
    a, b = noisy_bar_run(7, latency_us=0), noisy_bar_run(7, latency_us=40)
    np.testing.assert_array_equal(b["t"] - a["t"], np.full(a.size, 40))
    for name in ("x", "y", "p"):
        np.testing.assert_array_equal(a[name], b[name])


@pytest.mark.parametrize("rate_hz, seconds", [(0.2, 5.0), (3.0, 1.0)])
def test_shot_noise_rate_matches_poisson_per_pixel(rate_hz, seconds):
    cfg = SensorConfig(noise_rate_hz=rate_hz)
    sensor = DVSSensor(cfg, DVS128, seed=21)
    image = np.random.default_rng(0).uniform(0.2, 0.8, DVS128.shape)  # static texture: no signal events
    sensor.reset(0, image)
    period = 10_000
    packets = [sensor.step(t, image) for t in range(period, int(seconds * 1e6) + 1, period)]
    events = np.concatenate(packets)
    n_px = DVS128.width * DVS128.height
    mean = rate_hz * seconds * n_px
    assert abs(events.size - mean) < 5 * np.sqrt(mean)
    on_share = events["p"].mean()
    assert abs(on_share - 0.5) < 5 * np.sqrt(0.25 / events.size)
    # per pixel the counts are Poisson(λ): the share of silent pixels is e^-λ
    lam = rate_hz * seconds
    counts = np.bincount(events["y"].astype(np.int64) * DVS128.width + events["x"], minlength=n_px)
    p0 = np.exp(-lam)
    assert abs((counts == 0).mean() - p0) < 5 * np.sqrt(p0 * (1 - p0) / n_px)


def test_hot_pixels_are_a_fixed_seeded_set_firing_at_their_rate():
    cfg = SensorConfig(noise_rate_hz=0.0, hot_pixel_fraction=0.01, hot_pixel_rate_hz=100.0)
    sensor = DVSSensor(cfg, DVS128, seed=4)
    image = np.full(DVS128.shape, 0.5)
    sensor.reset(0, image)
    events = np.concatenate([sensor.step(t, image) for t in range(5_000, 1_000_001, 5_000)])
    hot = sensor.hot_pixels
    assert hot.size == round(0.01 * DVS128.width * DVS128.height)
    flat = events["y"].astype(np.int64) * DVS128.width + events["x"]
    assert set(np.unique(flat)) <= set(hot)
    mean = hot.size * 100.0
    assert abs(events.size - mean) < 5 * np.sqrt(mean)
    assert np.array_equal(hot, DVSSensor(cfg, DVS128, seed=4).hot_pixels)
    assert not np.array_equal(hot, DVSSensor(cfg, DVS128, seed=5).hot_pixels)


def test_refractory_period_spaces_events_and_the_reference_still_moves():
    size = SensorSize(8, 8)
    cfg = dataclasses.replace(QUIET, refractory_us=300)
    sensor = DVSSensor(cfg, size, seed=0)
    dark, bright = np.full(size.shape, 0.01), np.full(size.shape, 1.0)
    sensor.reset(0, dark)
    crossings = int(np.floor(np.log((1.0 + cfg.log_eps) / (0.01 + cfg.log_eps)) / cfg.threshold_on))  # 22
    up = sensor.step(1_000, bright)  # 22 levels in 1 ms, ~45 µs apart: most fall in refractory time
    assert 0 < up.size // (size.width * size.height) < crossings
    held = np.concatenate([sensor.step(t, bright) for t in range(2_000, 10_001, 1_000)])
    assert held.size == 0  # dropped events moved the reference too: nothing left to report
    down = sensor.step(10_100, dark)
    events = np.concatenate([up, down])
    flat = events["y"].astype(np.int64) * size.width + events["x"]
    for pixel in np.unique(flat):
        t = events["t"][flat == pixel]
        assert np.all(np.diff(t) >= 300)
    assert set(up["p"]) == {1} and set(down["p"]) == {0}


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    width=st.integers(1, 7),
    height=st.integers(1, 7),
    seed=st.integers(0, 2**32 - 1),
    gaps=st.lists(st.integers(1, 3_000), min_size=1, max_size=6),
    refractory_us=st.integers(0, 800),
    latency_us=st.integers(0, 100),
    noise_rate_hz=st.floats(0.0, 2_000.0),
    hot_pixel_fraction=st.floats(0.0, 1.0),
    sigma=st.floats(0.0, 0.1),
)
def test_property_sorted_inside_sensor_within_interval_and_refractory(
    width, height, seed, gaps, refractory_us, latency_us, noise_rate_hz, hot_pixel_fraction, sigma
):
    size = SensorSize(width, height)
    cfg = SensorConfig(
        threshold_sigma=sigma,
        refractory_us=refractory_us,
        latency_us=latency_us,
        noise_rate_hz=noise_rate_hz,
        hot_pixel_fraction=hot_pixel_fraction,
        hot_pixel_rate_hz=500.0,
    )
    rng = np.random.default_rng(seed)
    times = np.concatenate(([0], np.cumsum(gaps))).tolist()
    images = [rng.uniform(0.0, 1.0, size.shape) ** 3 for _ in times]
    sensor = DVSSensor(cfg, size, seed)
    sensor.reset(times[0], images[0])
    packets = []
    for t0, t1, image in zip(times[:-1], times[1:], images[1:]):
        packet = sensor.step(t1, image)
        validate_events(packet, size)  # sorted by t, x < width, y < height, p in {0, 1}
        assert np.all(packet["t"] > t0 + latency_us) and np.all(packet["t"] <= t1 + latency_us)
        packets.append(packet)
    events = np.concatenate(packets)
    assert events.tobytes() == simulate(zip(times, images), cfg, size, seed).tobytes()
    flat = events["y"].astype(np.int64) * width + events["x"]
    order = np.lexsort((events["t"], flat))
    same_pixel = flat[order][1:] == flat[order][:-1]
    assert np.all(np.diff(events["t"][order])[same_pixel] >= refractory_us)


@settings(max_examples=30, deadline=None)
@given(i0=st.floats(0.0, 1.0), i1=st.floats(0.0, 1.0), n_samples=st.integers(2, 12))
def test_property_count_does_not_depend_on_how_a_monotonic_ramp_is_sampled(i0, i1, n_samples):
    size = SensorSize(2, 1)
    cfg = QUIET
    step = np.log((i1 + cfg.log_eps) / (i0 + cfg.log_eps)) / cfg.threshold_on
    if abs(step - round(step)) < 1e-6:  # exactly on a level: the count is a matter of round-off
        return
    ramp = np.linspace(i0, i1, n_samples)
    events = simulate(((1_000 * k, np.full(size.shape, v)) for k, v in enumerate(ramp)), cfg, size, seed=1)
    assert events.size == 2 * int(np.floor(abs(step)))
    assert set(events["p"]) <= ({1} if i1 > i0 else {0})


@pytest.mark.parametrize(
    "field, value",
    [
        ("threshold_on", 0.0),
        ("threshold_on", float("nan")),
        ("threshold_off", -0.2),
        ("threshold_off", 6.0),
        ("threshold_sigma", -0.01),
        ("refractory_us", -1),
        ("refractory_us", 1.5),
        ("latency_us", -15),
        ("latency_us", 15.0),
        ("noise_rate_hz", -0.1),
        ("noise_rate_hz", float("inf")),
        ("hot_pixel_fraction", 1.5),
        ("hot_pixel_rate_hz", -1.0),
        ("log_eps", 0.0),
        ("log_eps", True),
    ],
)
def test_bad_config_value_names_the_field(field, value):
    with pytest.raises(ValueError, match=f"SensorConfig.{field} "):
        SensorConfig(**{field: value})


def test_bad_inputs_raise_clear_errors():
    size = SensorSize(6, 4)
    sensor = DVSSensor(SensorConfig(), size, seed=0)
    good = np.full(size.shape, 0.5)
    with pytest.raises(RuntimeError, match="reset"):
        sensor.step(10, good)
    with pytest.raises(ValueError, match=r"shape \(height, width\) = \(4, 6\)"):
        sensor.reset(0, np.zeros((6, 4)))
    sensor.reset(0, good)
    with pytest.raises(ValueError, match=r"\(4, 6\)"):
        sensor.step(10, np.zeros((4, 6, 3)))
    with pytest.raises(ValueError, match=r">= 0; 24 negative \(the lowest -0.1\) of its 24 pixels"):
        sensor.step(10, np.full(size.shape, -0.1))
    with pytest.raises(ValueError, match="finite linear intensities >= 0; 24 NaN of its 24 pixels"):
        sensor.step(10, np.full(size.shape, np.nan))  # no RuntimeWarning of numpy's on the way
    mixed = np.ones(size.shape)
    mixed[0, :3] = [np.nan, np.inf, -2.0]
    with pytest.raises(ValueError, match=r"1 NaN, 1 infinite, 1 negative \(the lowest -2\) of its 24 pixels"):
        sensor.step(10, mixed)
    with pytest.raises(ValueError, match="t_us must increase"):
        sensor.step(0, good)
    with pytest.raises(ValueError, match="t_us must be an integer"):
        sensor.step(10.5, good)
    with pytest.raises(ValueError, match="seed"):
        DVSSensor(SensorConfig(), size, seed=-1)
    with pytest.raises(ValueError, match="sensor_size"):
        DVSSensor(SensorConfig(), (6, 4), seed=0)


def test_rgb_to_intensity_matches_opencv_gray():
    rgb = np.random.default_rng(2).integers(0, 256, (16, 20, 3), dtype=np.uint8)
    ours = rgb_to_intensity(rgb)
    theirs = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY).astype(np.float64) / 255.0
    assert ours.shape == (16, 20)
    assert np.max(np.abs(ours - theirs)) <= 0.5 / 255 + 1e-9
    with pytest.raises(ValueError, match="rgb_uint8"):
        rgb_to_intensity(rgb.astype(np.float32))
