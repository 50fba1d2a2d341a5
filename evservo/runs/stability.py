"""Whether a run's image error oscillates: the stability rule of the gain sweeps (issue 18, item 1).

A run is *oscillating* when the image error of the target's true centre (the simulation's ground
truth, DVS pixels) holds a sustained periodic part or a growing envelope while the target moves
steadily or rests. The windows where the target itself changes speed (its start and its stop) and
:attr:`StabilityConfig.settle_s` after each are left out: a servo's lag builds up and overshoots
there whatever its gain, which is a transient, not an oscillation. Nothing before the target's first
start is judged (the arm waits for it).

How (:func:`oscillation`): the judged time is cut into intervals (between the excluded windows), each
interval into ``n = floor(length / segment_s)`` equal segments. In each segment the error (x and y)
loses its quadratic trend, and the amplitude of its strongest periodic part between
``min_frequency_hz`` and ``max_frequency_hz`` is read from a zero-padded spectrum: the power within
:data:`PEAK_HALF_WIDTH` of the strongest frequency, as the amplitude of a sinusoid of that power (for a
1-D sinusoid its amplitude; for a 2-D one the length of the amplitude vector). An interval oscillates when that
amplitude is at least ``min_amplitude_px`` in every one of its segments (sustained), or when its
last segment's amplitude is at least ``min_amplitude_px`` and ``growth_ratio`` times its first's
(growing). The figures it is decided on: ``amplitude_px`` (the largest over intervals of an interval's
smallest segment amplitude), ``growth`` (the largest last/first ratio) and ``frequency_hz`` (the
strongest segment's frequency).

The desired place of the centre is fixed during a run, so the periodic part and the envelope of the
error are those of the target's true image position (``target_px`` in the trace): each segment's mean
is removed anyway.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np


@dataclass(frozen=True)
class StabilityConfig:
    """The oscillation rule's thresholds (times in s, frequencies in Hz, amplitudes in DVS px).

    - ``settle_s`` = 0.3 s: left out after each change of the target's speed (its start, its stop).
      An assumption: the overshoot of a servo at the sweeps' gains (λ ≥ 4 /s settles to 30 % in 0.3 s,
      e^(−λt)) has passed by then; a slower servo's decay is a trend, which each segment removes.
    - ``ramp_accel_m_s2`` = 0.1 m/s²: the target counts as changing speed while its speed changes faster
      than this. An assumption: far below the scenarios' ramps (2–5 m/s²), so that a ramp is found
      whole, and above the speed noise of a pose differenced at 1 ms (zero: the path is exact).
    - ``segment_s`` = 0.5 s: the length a periodic part must hold over. An assumption: long enough
      for a full cycle at ``min_frequency_hz`` and 2.5 at the 5 Hz of the issue's test, short enough
      that the 1.5 s cruise of the sudden start at 0.3 m/s holds two segments after its settle time.
    - ``min_frequency_hz`` = 2 Hz: slower is a drift of the lag, not an oscillation (an assumption;
      one cycle per segment is the least a segment can show).
    - ``max_frequency_hz`` = 50 Hz: an assumption, a tenth of the 1 kHz control rate's Nyquist band:
      faster motion of several px is beyond the arm's joint accelerations; faster error is noise.
    - ``min_amplitude_px`` = 2.5 px: an assumption, 2.5 times the 1 px noise the rule must pass
      (white noise of σ 1 px on x and y reads 0.3–0.4 px here: the power near its strongest in-band
      frequency) and half the ±5 px oscillation it must flag; about 2 % of the DVS128's 128 px width.
      Chosen before any run was measured; the AVF on the textured top reads 1.6–2.5 px at 16–60 /s
      (docs/results.md), so its verdict sits near this threshold.
    - ``growth_ratio`` = 1.5: an envelope growing by half from the first segment to the last is
      growing (an assumption; a damped error shrinks, a sustained one stays near 1).
    """

    settle_s: float = 0.3
    ramp_accel_m_s2: float = 0.1
    segment_s: float = 0.5
    min_frequency_hz: float = 2.0
    max_frequency_hz: float = 50.0
    min_amplitude_px: float = 2.5
    growth_ratio: float = 1.5

    def __post_init__(self) -> None:
        for name in (
            "settle_s",
            "ramp_accel_m_s2",
            "segment_s",
            "min_frequency_hz",
            "max_frequency_hz",
            "min_amplitude_px",
        ):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) and v > 0):
                raise ValueError(f"stability {name} must be a finite number > 0, got {v!r}; give a positive value")
        g = self.growth_ratio
        if not (isinstance(g, int | float) and not isinstance(g, bool) and math.isfinite(g) and g > 1):
            raise ValueError(
                f"stability growth_ratio must be a finite number > 1 (1 would call a steady amplitude growing), "
                f"got {self.growth_ratio!r}"
            )
        if self.min_frequency_hz >= self.max_frequency_hz:
            raise ValueError(
                f"stability min_frequency_hz ({self.min_frequency_hz!r} Hz) must be below max_frequency_hz "
                f"({self.max_frequency_hz!r} Hz); lower the first or raise the second"
            )
        if self.min_frequency_hz * self.segment_s < 1.0:
            raise ValueError(
                f"stability segment_s ({self.segment_s!r} s) must hold one cycle at min_frequency_hz "
                f"({self.min_frequency_hz!r} Hz): segment_s × min_frequency_hz >= 1; lengthen it or raise the frequency"
            )

    def check_run(self, duration_s: float, onset_s: float | None = None) -> None:
        """Raise a clear error when a run of ``duration_s`` (s; the target starting at ``onset_s``)
        cannot hold the rule's windows: the settle time and one segment after the start."""
        start = 0.0 if onset_s is None else float(onset_s)
        need = start + self.settle_s + self.segment_s
        if need > duration_s:
            raise ValueError(
                f"stability windows longer than the run: onset {start:g} s + settle_s {self.settle_s:g} s + "
                f"segment_s {self.segment_s:g} s = {need:g} s > the run's {duration_s:g} s; lengthen the run "
                f"or shorten settle_s / segment_s"
            )

    def as_dict(self) -> dict:
        return asdict(self)


DEFAULT_STABILITY = StabilityConfig()

PEAK_HALF_WIDTH = 0.25
"""How far a periodic part's frequency may wander and still count as one component (relative to its
frequency; an assumption: a limit cycle of a nonlinear loop drifts by some tens of per cent)."""


@dataclass(frozen=True)
class Oscillation:
    """The verdict of :func:`oscillation` and the figures it rests on (px, Hz, a ratio; see the module)."""

    oscillating: bool | None
    """True or False; None when nothing could be judged (no onset, or no interval holds a segment)."""
    amplitude_px: float | None
    growth: float | None
    frequency_hz: float | None
    judged_s: float
    """Time judged (s): the segments' total length; 0 when no interval holds a segment."""


def speed_change_windows(time_s, target_xy_m, cfg: StabilityConfig = DEFAULT_STABILITY) -> list[tuple[float, float]]:
    """The excluded windows (s): every run of steps where the target's speed changes faster than
    ``ramp_accel_m_s2``, extended by ``settle_s`` after its end. ``target_xy_m`` (n, 2): its world x, y."""
    t = np.asarray(time_s, dtype=float)
    xy = np.asarray(target_xy_m, dtype=float)
    if t.size < 3:
        return []
    speed = np.linalg.norm(np.diff(xy, axis=0), axis=1) / np.diff(t)
    ts = 0.5 * (t[1:] + t[:-1])
    accel = np.abs(np.diff(speed) / np.diff(ts))
    ramp = np.concatenate([[False], accel > cfg.ramp_accel_m_s2, [False]])
    edges = np.flatnonzero(np.diff(ramp.astype(np.int8)))
    out = []
    for a, b in zip(edges[::2], edges[1::2], strict=True):
        out.append((float(t[a]), float(t[min(b, t.size - 1)]) + cfg.settle_s))
    return out


def _segment_amplitude(t: np.ndarray, e: np.ndarray, cfg: StabilityConfig) -> tuple[float, float]:
    """(amplitude px, frequency Hz) of the strongest periodic part of ``e`` (n, 2) in the band.

    The segment loses a quadratic trend (a lag that builds up or decays smoothly is not periodic); the
    periodic part is the spectrum's power within ``PEAK_HALF_WIDTH`` (relative) of its strongest
    in-band frequency (a limit cycle's frequency wanders by some tens of per cent), but never narrower
    than 1.5 resolution widths (1.5 / segment length) so that a pure sinusoid's main lobe is counted
    whole; the amplitude is that of the sinusoid of the same power, √2 × its RMS."""
    dt = float(np.median(np.diff(t)))
    x = (t - t.mean()) / max(float(np.ptp(t)), dt)
    A = np.column_stack([np.ones_like(x), x, x**2])
    coef, *_ = np.linalg.lstsq(A, e, rcond=None)
    r = e - A @ coef
    n = len(t)
    nfft = 1 << int(math.ceil(math.log2(8 * n)))
    X = np.fft.rfft(r, n=nfft, axis=0)
    f = np.fft.rfftfreq(nfft, dt)
    power = np.sum(np.abs(X) ** 2, axis=1)  # both components
    band = (f >= cfg.min_frequency_hz) & (f <= cfg.max_frequency_hz)
    if not band.any():
        return 0.0, float("nan")
    f0 = float(f[band][int(np.argmax(power[band]))])
    half = max(PEAK_HALF_WIDTH * f0, 1.5 / (n * dt))
    near = band & (np.abs(f - f0) <= half)
    # Parseval with zero padding: mean square of r = 2 Σ_k |X_k|² / (n · nfft) over the one-sided bins
    mean_square = 2.0 * float(np.sum(power[near])) / (n * nfft)
    return math.sqrt(2.0 * mean_square), f0


def oscillation(
    time_s, error_xy_px, target_xy_m, onset_s: float | None = None, cfg: StabilityConfig = DEFAULT_STABILITY
) -> Oscillation:
    """Whether the image error oscillates (the module docstring's rule).

    ``time_s`` (n,) s, increasing; ``error_xy_px`` (n, 2) or (n,) the true centre's image error or its
    image position (px; only its periodic part counts); ``target_xy_m`` (n, 2) the target's world x, y
    (m), from which its starts and stops are found; ``onset_s`` the target's first start (s; None: found
    from ``target_xy_m``). Steps with a non-finite error are dropped (a target off the image is a loss,
    judged apart)."""
    t = np.asarray(time_s, dtype=float)
    e = np.asarray(error_xy_px, dtype=float)
    e = e[:, None] if e.ndim == 1 else e
    if e.shape[0] != t.size or np.asarray(target_xy_m).shape[0] != t.size:
        raise ValueError(
            f"time_s, error_xy_px and target_xy_m need one row per step, got {t.size}, {e.shape[0]} and "
            f"{np.asarray(target_xy_m).shape[0]}"
        )
    windows = speed_change_windows(t, target_xy_m, cfg)
    start = onset_s if onset_s is not None else (windows[0][0] if windows else None)
    if start is None or t.size < 3:
        return Oscillation(None, None, None, None, 0.0)
    judged = t >= start
    for a, b in windows:
        judged &= ~((t >= a) & (t < b))
    judged &= np.all(np.isfinite(e), axis=1)
    idx = np.flatnonzero(judged)
    intervals = np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1) if idx.size else []
    dt = float(np.median(np.diff(t)))
    best_amp, best_growth, best_f, strongest, total, osc = None, None, None, -1.0, 0.0, False
    for iv in intervals:
        length = iv.size * dt
        n_seg = int(math.floor(length / cfg.segment_s + 1e-9))
        if n_seg < 1:
            continue
        parts = np.array_split(iv, n_seg)
        res = [_segment_amplitude(t[p], e[p], cfg) for p in parts]
        amps = [a for a, _ in res]
        total += sum(p.size for p in parts) * dt
        sustained = min(amps)
        growth = amps[-1] / amps[0] if n_seg >= 2 and amps[0] > 0 else None
        if sustained >= cfg.min_amplitude_px:
            osc = True
        if growth is not None and growth >= cfg.growth_ratio and amps[-1] >= cfg.min_amplitude_px:
            osc = True
        best_amp = sustained if best_amp is None else max(best_amp, sustained)
        if growth is not None:
            best_growth = growth if best_growth is None else max(best_growth, growth)
        k = int(np.argmax(amps))
        if amps[k] > strongest:
            strongest, best_f = amps[k], res[k][1]
    return Oscillation(osc if total > 0 else None, best_amp, best_growth, best_f, total)
