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
  uniform in time; optional hot pixels (a fixed set) at ``hot_pixel_rate_hz``
  (:mod:`evservo.sensor.noise`: drawn ahead, so it does not depend on the sampling). Noise events
  are additive: they do not move ``L_ref``;
- refractory period: an event less than ``refractory_us`` after the previous *emitted* event
  of its pixel (signal or noise) is dropped. A dropped signal event still moves ``L_ref``: in
  the circuit the differencing amplifier is held in reset and its memorised level follows the
  photoreceptor, so the change is lost rather than reported late;
- a constant ``latency_us`` is added to every time (it keeps the global order).

Everything random comes from one ``numpy.random.Generator`` seeded with ``seed``: the same
seed and the same calls give the same events, bit for bit.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from ..events import EVENT_DTYPE, SensorSize, empty_events
from ..images import RGB_LUMA_WEIGHTS, rgb_to_intensity  # noqa: F401 (part of the sensor's face)
from .config import MIN_THRESHOLD, SensorConfig
from .kernels import all_finite_non_negative, emit_events, threshold_crossings
from .noise import NoiseSource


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
        self._image: np.ndarray | None = None
        self._l_prev = self._l_ref = np.empty(0)
        self._t_prev = 0
        self._last_t = np.empty(0, np.int64)
        self._noise: NoiseSource | None = None
        self.samples = 0
        """Samples taken since the last :meth:`reset` (the reset's image not counted)."""

    @property
    def thresholds(self) -> tuple[np.ndarray, np.ndarray]:
        """Per-pixel (ON, OFF) thresholds in log units, each of shape (height, width) (copies)."""
        shape = self.sensor_size.shape
        return self._thr_on.reshape(shape).copy(), self._thr_off.reshape(shape).copy()

    @property
    def hot_pixels(self) -> np.ndarray:
        """Flat indices ``y * width + x`` of the hot pixels, ascending."""
        return self._hot.copy()

    def _flat_image(self, image, name: str) -> np.ndarray:
        img = np.asarray(image)
        if img.shape != self.sensor_size.shape or not np.issubdtype(img.dtype, np.number):
            raise ValueError(
                f"{name} must be a numeric array of shape (height, width) = {self.sensor_size.shape}, "
                f"got {img.dtype} {img.shape}; convert a uint8 RGB render with rgb_to_intensity"
            )
        flat = np.ascontiguousarray(img, dtype=np.float64).ravel()
        if not all_finite_non_negative(flat):
            raise ValueError(f"{name} must hold finite linear intensities >= 0; {_bad_values(flat)}")
        return flat

    @staticmethod
    def _check_time(t_us) -> int:
        if isinstance(t_us, bool) or not isinstance(t_us, (int, np.integer)):
            raise ValueError(f"t_us must be an integer time in µs, got {t_us!r}; use evservo.events.seconds_to_us")
        return int(t_us)

    def reset(self, t_us: int, image) -> None:
        """Start at ``t_us`` (µs) with every pixel's reference at the log of ``image``; no events."""
        t = self._check_time(t_us)
        flat = self._flat_image(image, "image")
        self._image = flat.copy()
        self._l_prev = np.log(flat + self.config.log_eps)
        self._l_ref = self._l_prev.copy()
        self._t_prev = t
        self._last_t = np.full(flat.size, np.iinfo(np.int64).min // 2, np.int64)
        c = self.config
        self._noise = NoiseSource(self._rng, flat.size, c.noise_rate_hz, self._hot, c.hot_pixel_rate_hz, t)
        self.samples = 0

    def step(self, t_us: int, image, trusted: bool = False) -> np.ndarray:
        """Events (EVENT_DTYPE, sorted by t) of the interval since the previous sample, up to ``t_us``.

        Event times lie in ``(t_prev, t_us]`` plus ``latency_us``. ``trusted``: the caller guarantees
        a float64 image of the sensor's shape with finite values >= 0 (a renderer's), so it is not
        checked again.
        """
        if self._image is None:
            raise RuntimeError("DVSSensor.step called before reset(t_us, image): give the sensor a first image")
        t1 = self._check_time(t_us)
        t0 = self._t_prev
        if t1 <= t0:
            raise ValueError(f"t_us must increase from sample to sample: got {t1} µs after {t0} µs")
        flat = image.ravel() if trusted else self._flat_image(image, "image")
        c = self.config
        pix_s, t_s, p_s = threshold_crossings(
            flat, self._image, self._l_prev, self._l_ref, self._thr_on, self._thr_off, c.log_eps, t0, t1
        )
        pix_n, t_n, p_n = self._noise.take(t1)
        self._t_prev = t1
        self.samples += 1
        out = np.empty(t_s.size + t_n.size, EVENT_DTYPE)
        kept = emit_events(
            pix_s, t_s, p_s, pix_n, t_n, p_n, self._last_t, c.refractory_us, c.latency_us, self.sensor_size.width, out
        )
        return out if kept == out.size else out[:kept].copy()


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


def _bad_values(flat: np.ndarray) -> str:
    """What is wrong in a flat image that fails :func:`all_finite_non_negative`: how many pixels are NaN,
    infinite or negative (with the lowest), out of how many."""
    nan, inf = np.isnan(flat), np.isinf(flat)
    negative = flat < 0  # NaN compares False; -inf counts as infinite and negative
    parts = [f"{int(n):,} {what}" for n, what in ((nan.sum(), "NaN"), (inf.sum(), "infinite")) if n]
    if negative.any():
        parts.append(f"{int(negative.sum()):,} negative (the lowest {flat[negative].min():g})")
    return f"{', '.join(parts)} of its {flat.size:,} pixels"
