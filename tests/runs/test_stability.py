"""The oscillation rule (evservo/runs/stability.py) on synthetic traces whose answer is known by
construction: a damped step, 1 px noise, a sustained ±5 px oscillation at 5 Hz, a growing one."""

from __future__ import annotations

import numpy as np
import pytest

from evservo.runs.stability import DEFAULT_STABILITY, StabilityConfig, oscillation, speed_change_windows

DT = 0.001
T = np.arange(0.0, 3.0, DT)
ONSET, ACCEL, SPEED, CRUISE_M = 0.5, 5.0, 0.3, 0.45


def _target_xy() -> np.ndarray:
    """The sudden start's path, worked out by hand: wait 0.5 s, 5 m/s² to 0.3 m/s, 0.45 m, stop at 5 m/s²."""
    ramp = SPEED / ACCEL
    t_cruise_end = ONSET + ramp + (CRUISE_M - 0.5 * ACCEL * ramp**2) / SPEED
    x = np.zeros_like(T)
    for i, t in enumerate(T):
        if t < ONSET:
            x[i] = 0.0
        elif t < ONSET + ramp:
            x[i] = 0.5 * ACCEL * (t - ONSET) ** 2
        elif t < t_cruise_end:
            x[i] = 0.5 * ACCEL * ramp**2 + SPEED * (t - ONSET - ramp)
        else:
            tau = min(t - t_cruise_end, ramp)
            x[i] = 0.5 * ACCEL * ramp**2 + SPEED * (t_cruise_end - ONSET - ramp) + SPEED * tau - 0.5 * ACCEL * tau**2
    return np.column_stack([x, np.zeros_like(x)])


TARGET = _target_xy()
STOP_END = ONSET + SPEED / ACCEL + (CRUISE_M - 0.5 * ACCEL * (SPEED / ACCEL) ** 2) / SPEED + SPEED / ACCEL


def _after_onset(signal: np.ndarray) -> np.ndarray:
    return np.where(T >= ONSET, signal, 0.0)


def test_windows_are_the_ramps_and_their_settle_time():
    w = speed_change_windows(T, TARGET)
    assert len(w) == 2
    (a0, b0), (a1, b1) = w
    assert a0 == pytest.approx(ONSET, abs=3 * DT)
    assert b0 == pytest.approx(ONSET + SPEED / ACCEL + DEFAULT_STABILITY.settle_s, abs=3 * DT)
    assert b1 == pytest.approx(STOP_END + DEFAULT_STABILITY.settle_s, abs=3 * DT)
    assert a1 == pytest.approx(STOP_END - SPEED / ACCEL, abs=3 * DT)


def test_damped_step_is_not_oscillating():
    # an underdamped second-order step (ζ = 0.3, 6 Hz): rings at the onset, dies in the settle window
    wn, zeta, tau = 2 * np.pi * 6.0, 0.3, T - ONSET
    wd = wn * np.sqrt(1 - zeta**2)
    step = 20.0 * np.exp(-zeta * wn * tau) * np.cos(wd * tau)
    v = oscillation(T, _after_onset(step), TARGET)
    assert not v.oscillating
    assert v.amplitude_px < 0.1 * DEFAULT_STABILITY.min_amplitude_px
    assert v.judged_s >= 1.0


def test_one_px_noise_is_not_oscillating():
    rng = np.random.default_rng(0)
    e = rng.normal(0.0, 1.0, size=(T.size, 2)) + np.array([8.0, -3.0])  # a steady lag plus 1 px noise
    v = oscillation(T, e, TARGET)
    assert not v.oscillating
    assert v.amplitude_px < 0.5  # white noise of σ 1 px: the power near its strongest frequency, ~0.35 px


def test_sustained_5px_at_5hz_is_oscillating_and_measured():
    e = _after_onset(5.0 * np.sin(2 * np.pi * 5.0 * T))
    v = oscillation(T, np.column_stack([e, np.zeros_like(e)]), TARGET)
    assert v.oscillating
    assert v.amplitude_px == pytest.approx(5.0, rel=0.1)
    assert v.frequency_hz == pytest.approx(5.0, abs=0.3)
    assert v.growth == pytest.approx(1.0, abs=0.15)


def test_growing_oscillation_is_oscillating_by_its_envelope():
    # during the cruise only: 0.5 px after the onset's settle time, doubling every 0.25 s, so that its
    # first segment stays below the amplitude threshold and only the envelope can flag it
    cruise = (T >= ONSET) & (T < STOP_END - SPEED / ACCEL)
    e = np.where(cruise, 0.5 * np.exp(np.log(2) / 0.25 * (T - 0.9)) * np.sin(2 * np.pi * 5.0 * T), 0.0)
    v = oscillation(T, e, TARGET)
    assert v.amplitude_px < DEFAULT_STABILITY.min_amplitude_px  # not sustained: its first segment is small
    assert v.growth > DEFAULT_STABILITY.growth_ratio
    assert v.oscillating


def test_oscillation_only_inside_the_excluded_windows_is_not_flagged():
    in_window = np.zeros(T.size, bool)
    for a, b in speed_change_windows(T, TARGET):
        in_window |= (T >= a) & (T < b)
    e = np.where(in_window, 10.0 * np.sin(2 * np.pi * 5.0 * T), 0.0)
    assert not oscillation(T, e, TARGET).oscillating


def test_a_slow_drift_of_the_lag_is_not_an_oscillation():
    e = _after_onset(15.0 * np.exp(-(T - ONSET) / 1.0))  # λ = 1 /s: a decay over seconds
    assert not oscillation(T, e, TARGET).oscillating


@pytest.mark.parametrize(
    "field, value",
    [
        ("settle_s", 0.0),
        ("segment_s", -1.0),
        ("min_amplitude_px", 0.0),
        ("min_frequency_hz", float("nan")),
        ("max_frequency_hz", -5.0),
        ("ramp_accel_m_s2", 0.0),
        ("growth_ratio", 1.0),
    ],
)
def test_non_positive_thresholds_are_refused_by_name(field, value):
    with pytest.raises(ValueError, match=field):
        StabilityConfig(**{field: value})


def test_windows_longer_than_the_run_are_refused():
    cfg = StabilityConfig(segment_s=2.0)
    with pytest.raises(ValueError, match="longer than the run"):
        cfg.check_run(duration_s=1.5, onset_s=0.5)
    cfg.check_run(duration_s=3.0, onset_s=0.5)  # 0.5 + 0.3 + 2.0 fits in 3 s: no error


def test_a_run_too_short_to_judge_is_not_judged():
    short = T < ONSET + 0.5  # ends inside the onset's settle time + one segment
    v = oscillation(T[short], np.zeros(short.sum()), TARGET[short])
    assert v.oscillating is None and v.judged_s == 0.0
