"""The DVS128 model: intensity images in, events out.

Built like the public simulators v2e (Hu, Liu & Delbruck 2021, "v2e: From video frames to
realistic DVS events") and ESIM (Rebecq, Gehrig & Scaramuzza 2018), with the numbers of the
DVS128 (Lichtsteiner, Posch & Delbruck 2008, IEEE JSSC 43(2), "A 128×128 120 dB 15 µs latency
asynchronous temporal contrast vision sensor").

Per pixel, in the sensor's pixel grid (``x`` column, ``y`` row, origin top-left):

- log intensity ``L = log(I + log_eps)`` of a linear intensity image ``I >= 0``;
- a reference ``L_ref``; while ``L − L_ref >= θ_on`` the pixel emits an ON event and raises
  ``L_ref`` by ``θ_on`` (OFF: ``L_ref − L >= θ_off``, lowers it by ``θ_off``), so a change
  spanning n thresholds gives n events; θ are drawn once per pixel from the seed;
- between two samples L is interpolated linearly in time, and each event gets the time at
  which that line crosses its level (ceil to whole µs, so it lies in ``(t_prev, t]``);
- background activity: Poisson shot noise of ``noise_rate_hz`` per pixel, random polarity,
  uniform in the interval; optional hot pixels (a fixed set) at ``hot_pixel_rate_hz``.
  Noise events are additive: they do not move ``L_ref``;
- refractory period: an event less than ``refractory_us`` after the previous *emitted* event
  of its pixel (signal or noise) is dropped. A dropped signal event still moves ``L_ref``: in
  the circuit the differencing amplifier is held in reset and its memorised level follows the
  photoreceptor, so the change is lost rather than reported late;
- a constant ``latency_us`` is added to every time (it keeps the global order).

Everything random comes from one ``numpy.random.Generator`` seeded with ``seed``: the same
seed and the same calls give the same events, bit for bit.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, fields

import numpy as np
from numba import njit

from ..events import EVENT_DTYPE, SensorSize, empty_events

MIN_THRESHOLD = 0.01
"""Floor (log units) for a pixel's drawn threshold, as v2e clips its mismatched thresholds."""

CROSSING_TOLERANCE = 1e-9
"""A level counts as reached when it is missed by less than this fraction of the threshold:
float round-off must not swallow the event of a change that is an exact multiple of it."""

_LIMITS = {  # field: (kind, lower, upper); kind "f" float, "i" integer µs
    "threshold_on": ("f", MIN_THRESHOLD, 5.0),
    "threshold_off": ("f", MIN_THRESHOLD, 5.0),
    "threshold_sigma": ("f", 0.0, 1.0),
    "refractory_us": ("i", 0, 1_000_000),
    "latency_us": ("i", 0, 1_000_000),
    "noise_rate_hz": ("f", 0.0, 10_000.0),
    "hot_pixel_fraction": ("f", 0.0, 1.0),
    "hot_pixel_rate_hz": ("f", 0.0, 100_000.0),
    "log_eps": ("f", 1e-12, 1_000.0),
}


@dataclass(frozen=True)
class SensorConfig:
    """Parameters of the DVS128 model; defaults are a DVS128 at nominal biases.

    - ``threshold_on``, ``threshold_off`` (log units, 0.2): ON/OFF contrast thresholds. Set by
      biases on the DVS128 (Lichtsteiner 2008); 0.2 is v2e's default (``pos_thres``,
      ``neg_thres``) and esim_torch's.
    - ``threshold_sigma`` (log units, 0.02): per-pixel threshold mismatch, one normal draw per
      pixel and polarity, floored at MIN_THRESHOLD; Lichtsteiner 2008 report about 2 % (2.1 %)
      contrast-threshold mismatch (v2e's default ``sigma_thres`` is 0.03).
    - ``refractory_us`` (µs, 100): per-pixel dead time after an event. Bias-set on the chip
      (Vrefr), so no datasheet value: v2e's command line defaults to 500 µs, ESIM to 0, and the
      project's real eDVS128 recordings show same-polarity bursts 1–3 µs apart. 100 µs caps a
      pixel at 10 events per 1 ms sample, which keeps a hard render edge from flooding.
    - ``latency_us`` (µs, 15): constant delay added to every event; the DVS128's minimum
      latency at high illumination (Lichtsteiner 2008, the "15 µs" of the title).
    - ``noise_rate_hz`` (Hz per pixel, 0.2): background activity as Poisson shot noise of
      random polarity; the project's real DVS128 recordings show about 0.1–0.5 Hz per pixel.
    - ``hot_pixel_fraction`` (0) and ``hot_pixel_rate_hz`` (Hz, 10): a fixed, seeded set of
      that share of pixels fires Poisson events of random polarity at that rate on top (a
      modelling choice: 50× the background rate; real sensors vary).
    - ``log_eps`` (intensity units, 1e-3): offset in ``log(I + eps)`` for images in 0..1, as
      ESIM's ``log_eps``; it stands for dark current and bounds the log contrast of black.

    Every field is checked; a bad value raises ``ValueError`` naming it and its range.
    """

    threshold_on: float = 0.2
    threshold_off: float = 0.2
    threshold_sigma: float = 0.02
    refractory_us: int = 100
    latency_us: int = 15
    noise_rate_hz: float = 0.2
    hot_pixel_fraction: float = 0.0
    hot_pixel_rate_hz: float = 10.0
    log_eps: float = 1e-3

    def __post_init__(self) -> None:
        for f in fields(self):
            kind, lo, hi = _LIMITS[f.name]
            value = getattr(self, f.name)
            unit = "an integer (µs)" if kind == "i" else "a number"
            ok_type = (
                isinstance(value, (int, np.integer)) if kind == "i" else isinstance(value, (int, float, np.number))
            )
            if isinstance(value, bool) or not ok_type or not (lo <= value <= hi):
                raise ValueError(f"SensorConfig.{f.name} must be {unit} in [{lo}, {hi}], got {value!r}")


def rgb_to_intensity(rgb_uint8: np.ndarray) -> np.ndarray:
    """An RGB(A) uint8 render ``(height, width, 3|4)`` → a float64 image in 0..1 (Rec. 601 luma).

    Luma of the encoded values, as v2e feeds its emulator; alpha is ignored.
    """
    rgb = np.asarray(rgb_uint8)
    if rgb.dtype != np.uint8 or rgb.ndim != 3 or rgb.shape[2] not in (3, 4):
        raise ValueError(
            f"rgb_uint8 must be a uint8 array of shape (height, width, 3 or 4), got {rgb.dtype} {rgb.shape}"
        )
    weights = np.array([0.299, 0.587, 0.114]) / 255.0
    return rgb[..., :3] @ weights


@njit(cache=True)
def _threshold_crossings(l_prev, l_new, l_ref, thr_on, thr_off, t0, t1):  # pragma: no cover (jitted)
    """Events of one sample interval from the flat log images; moves ``l_ref`` in place.

    Returns (pixel index, time µs, polarity), ordered by pixel then time.
    """
    n_px = l_new.size
    counts = np.zeros(n_px, np.int64)
    total = 0
    for i in range(n_px):
        d = l_new[i] - l_ref[i]
        if d > 0.0:
            n = int(math.floor(d / thr_on[i] + CROSSING_TOLERANCE))
        else:
            n = -int(math.floor(-d / thr_off[i] + CROSSING_TOLERANCE))
        counts[i] = n
        total += abs(n)
    pix = np.empty(total, np.int64)
    t = np.empty(total, np.int64)
    p = np.empty(total, np.int8)
    dt = float(t1 - t0)
    j = 0
    for i in range(n_px):
        n = counts[i]
        if n == 0:
            continue
        step = thr_on[i] if n > 0 else -thr_off[i]
        span = l_new[i] - l_prev[i]
        for k in range(1, abs(n) + 1):
            level = l_ref[i] + k * step
            f = (level - l_prev[i]) / span if span != 0.0 else 1.0
            f = min(max(f, 0.0), 1.0)
            pix[j] = i
            t[j] = min(max(int(math.ceil(t0 + f * dt)), t0 + 1), t1)
            p[j] = 1 if n > 0 else 0
            j += 1
        l_ref[i] += abs(n) * step
    return pix, t, p


@njit(cache=True)
def _refractory_keep(pix, t, last_t, refractory_us):  # pragma: no cover (jitted)
    """Mask of the events (time-ordered) that come ``>= refractory_us`` after their pixel's last kept one."""
    keep = np.zeros(t.size, np.bool_)
    for j in range(t.size):
        i = pix[j]
        if t[j] - last_t[i] >= refractory_us:
            keep[j] = True
            last_t[i] = t[j]
    return keep


class DVSSensor:
    """A stateful DVS128 pixel array: :meth:`reset` with a first image, then :meth:`step` per sample.

    ``config``: :class:`SensorConfig`; ``sensor_size``: the pixel array (images are
    ``sensor_size.shape`` = (height, width)); ``seed``: int >= 0 for the one random generator.
    Per-pixel thresholds and the hot-pixel set are drawn here, once.
    """

    def __init__(self, config: SensorConfig, sensor_size: SensorSize, seed: int) -> None:
        if not isinstance(config, SensorConfig):
            raise ValueError(f"config must be an evservo.sensor.SensorConfig, got {type(config).__name__}")
        if not isinstance(sensor_size, SensorSize):
            raise ValueError(f"sensor_size must be an evservo.events.SensorSize, got {type(sensor_size).__name__}")
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
        self.config, self.sensor_size, self.seed = config, sensor_size, int(seed)
        self._rng = np.random.default_rng(self.seed)
        n_px = sensor_size.width * sensor_size.height
        c = config
        self._thr_on = np.maximum(self._rng.normal(c.threshold_on, c.threshold_sigma, n_px), MIN_THRESHOLD)
        self._thr_off = np.maximum(self._rng.normal(c.threshold_off, c.threshold_sigma, n_px), MIN_THRESHOLD)
        n_hot = int(round(c.hot_pixel_fraction * n_px))
        self._hot = np.sort(self._rng.choice(n_px, size=n_hot, replace=False)).astype(np.int64)
        self._l_ref: np.ndarray | None = None
        self._l_prev: np.ndarray | None = None
        self._t_prev = 0
        self._last_t = np.empty(0, np.int64)

    @property
    def thresholds(self) -> tuple[np.ndarray, np.ndarray]:
        """Per-pixel (ON, OFF) thresholds in log units, each of shape (height, width) (copies)."""
        shape = self.sensor_size.shape
        return self._thr_on.reshape(shape).copy(), self._thr_off.reshape(shape).copy()

    @property
    def hot_pixels(self) -> np.ndarray:
        """Flat indices ``y * width + x`` of the hot pixels, ascending."""
        return self._hot.copy()

    def _log_image(self, image, name: str) -> np.ndarray:
        img = np.asarray(image)
        if img.shape != self.sensor_size.shape or not np.issubdtype(img.dtype, np.number):
            raise ValueError(
                f"{name} must be a numeric array of shape (height, width) = {self.sensor_size.shape}, "
                f"got {img.dtype} {img.shape}; convert a uint8 RGB render with rgb_to_intensity"
            )
        flat = img.astype(np.float64, copy=False).ravel()
        low = flat.min()
        if not (low >= 0.0 and np.isfinite(flat.max())):
            raise ValueError(f"{name} must hold finite linear intensities >= 0, got values down to {low}")
        return np.log(flat + self.config.log_eps)

    @staticmethod
    def _check_time(t_us) -> int:
        if isinstance(t_us, bool) or not isinstance(t_us, (int, np.integer)):
            raise ValueError(f"t_us must be an integer time in µs, got {t_us!r}; use evservo.events.seconds_to_us")
        return int(t_us)

    def reset(self, t_us: int, image) -> None:
        """Start at ``t_us`` (µs) with every pixel's reference at the log of ``image``; no events."""
        t = self._check_time(t_us)
        self._l_prev = self._log_image(image, "image")
        self._l_ref = self._l_prev.copy()
        self._t_prev = t
        self._last_t = np.full(self._l_ref.size, np.iinfo(np.int64).min // 2, np.int64)

    def step(self, t_us: int, image) -> np.ndarray:
        """Events (EVENT_DTYPE, sorted by t) of the interval since the previous sample, up to ``t_us``.

        Event times lie in ``(t_prev, t_us]`` plus ``latency_us``.
        """
        if self._l_ref is None:
            raise RuntimeError("DVSSensor.step called before reset(t_us, image): give the sensor a first image")
        t1 = self._check_time(t_us)
        t0 = self._t_prev
        if t1 <= t0:
            raise ValueError(f"t_us must increase from sample to sample: got {t1} µs after {t0} µs")
        l_new = self._log_image(image, "image")
        pix_s, t_s, p_s = _threshold_crossings(self._l_prev, l_new, self._l_ref, self._thr_on, self._thr_off, t0, t1)
        pix_n, t_n, p_n = self._noise(t0, t1)
        self._l_prev, self._t_prev = l_new, t1
        pix = np.concatenate((pix_s, pix_n))
        t = np.concatenate((t_s, t_n))
        p = np.concatenate((p_s, p_n))
        order = np.argsort(t, kind="stable")
        pix, t, p = pix[order], t[order], p[order]
        if self.config.refractory_us > 0:
            keep = _refractory_keep(pix, t, self._last_t, self.config.refractory_us)
            pix, t, p = pix[keep], t[keep], p[keep]
        elif t.size:
            self._last_t[pix] = t  # time-ordered, so the last write per pixel is its latest event
        out = np.empty(t.size, EVENT_DTYPE)
        out["t"] = t + self.config.latency_us
        out["x"] = pix % self.sensor_size.width
        out["y"] = pix // self.sensor_size.width
        out["p"] = p
        return out

    def _noise(self, t0: int, t1: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Shot noise on all pixels and hot-pixel events in ``(t0, t1]``; the same draws whatever the rates."""
        rng, dt_s = self._rng, (t1 - t0) * 1e-6
        n_px = self._l_ref.size
        n_noise = int(rng.poisson(self.config.noise_rate_hz * dt_s * n_px))
        hot_counts = rng.poisson(self.config.hot_pixel_rate_hz * dt_s, size=self._hot.size)
        pix = np.concatenate((rng.integers(0, n_px, size=n_noise), np.repeat(self._hot, hot_counts)))
        t = rng.integers(t0 + 1, t1 + 1, size=pix.size)
        p = rng.integers(0, 2, size=pix.size).astype(np.int8)
        return pix.astype(np.int64), t.astype(np.int64), p


def simulate(
    samples: Iterable[tuple[int, np.ndarray]], config: SensorConfig, sensor_size: SensorSize, seed: int
) -> np.ndarray:
    """Events of a whole sequence of ``(t_us, image)`` samples: the first resets, the rest step.

    Returns one EVENT_DTYPE array sorted by t (empty for fewer than two samples).
    """
    sensor = DVSSensor(config, sensor_size, seed)
    packets = []
    for k, (t_us, image) in enumerate(samples):
        if k == 0:
            sensor.reset(t_us, image)
        else:
            packets.append(sensor.step(t_us, image))
    return np.concatenate(packets) if packets else empty_events()
