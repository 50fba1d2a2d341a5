"""Parameters of the DVS128 model (:class:`SensorConfig`), with their sources."""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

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
