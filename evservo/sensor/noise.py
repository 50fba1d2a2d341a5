"""Background activity of the DVS model: Poisson shot noise on every pixel and hot pixels.

The noise is drawn ahead in blocks of :data:`BLOCK_US` µs of sensor time from the sensor's own
generator, so that the noise a stream gets does not depend on how the time is cut into samples
(an adaptive sampler may take 1 or 10 samples per ms: the same seed gives the same noise).
Noise events do not move a pixel's reference (they are additive, as in v2e's shot-noise model).
"""

from __future__ import annotations

import numpy as np

BLOCK_US = 100_000
"""Noise is drawn for this much sensor time at once (µs; a bookkeeping choice, no physical meaning)."""


class NoiseSource:
    """Time-ordered noise events ``(pixel index, t µs, polarity)`` from ``t_start_us`` on.

    ``noise_rate_hz``: shot noise per pixel; ``hot_pixels``: flat indices of the hot set firing at
    ``hot_rate_hz`` each; ``n_px``: pixels in the array; ``rng``: the sensor's generator.
    """

    def __init__(
        self,
        rng: np.random.Generator,
        n_px: int,
        noise_rate_hz: float,
        hot_pixels: np.ndarray,
        hot_rate_hz: float,
        t_start_us: int,
    ) -> None:
        self._rng, self._n_px = rng, n_px
        self._rate, self._hot, self._hot_rate = noise_rate_hz, hot_pixels, hot_rate_hz
        self._drawn_until = t_start_us
        self._pix = np.empty(0, np.int64)
        self._t = np.empty(0, np.int64)
        self._p = np.empty(0, np.int8)

    def _draw_block(self) -> None:
        rng, t0 = self._rng, self._drawn_until
        seconds = BLOCK_US * 1e-6
        n = int(rng.poisson(self._rate * seconds * self._n_px)) if self._rate > 0 else 0
        hot_counts = rng.poisson(self._hot_rate * seconds, size=self._hot.size) if self._hot.size else np.zeros(0, int)
        pix = np.concatenate((rng.integers(0, self._n_px, size=n), np.repeat(self._hot, hot_counts))).astype(np.int64)
        t = rng.integers(t0 + 1, t0 + BLOCK_US + 1, size=pix.size).astype(np.int64)
        p = rng.integers(0, 2, size=pix.size).astype(np.int8)
        order = np.argsort(t, kind="stable")
        self._pix = np.concatenate((self._pix, pix[order]))
        self._t = np.concatenate((self._t, t[order]))
        self._p = np.concatenate((self._p, p[order]))
        self._drawn_until = t0 + BLOCK_US

    def take(self, t1_us: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The noise events with ``t <= t1_us`` not taken yet, in time order."""
        if self._rate <= 0 and self._hot.size == 0:
            return self._pix, self._t, self._p
        while self._drawn_until < t1_us:
            self._draw_block()
        k = int(np.searchsorted(self._t, t1_us, side="right"))
        out = self._pix[:k], self._t[:k], self._p[:k]
        self._pix, self._t, self._p = self._pix[k:], self._t[k:], self._p[k:]
        return out
