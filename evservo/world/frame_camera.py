"""The conventional hand camera's whole pipeline: frame rate, exposure (with motion blur) and the
delay until a frame's features can drive the servo.

A frame-based servo pays, on every frame, half the exposure, the transfer of the frame, its
processing (segmentation, moments) and then the robot controller's cycle (that last part is the
arm's, :class:`evservo.control.arm_drive.ArmDriveConfig`, paid by both sensors alike). Frame ``k`` is
exposed over ``[k·T, k·T + E]`` (``T = 1 / frame_rate_hz``, ``E = exposure_s``); its image is the
mean of the scene over that window (motion blur), and its features exist from
``k·T + E/2 + delay_s``: ``delay_s`` runs from the exposure's midpoint to the moment the servo
can use the features. Times in seconds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

MC1324_FRAME_BYTES = 1280 * 1024
"""A full 8-bit frame of the paper's conventional camera, the Mikrotron MC1324 (1280 × 1024 CMOS,
GigE Vision; Mikrotron, "MC132x High Speed CMOS GigE Vision Camera, Users Manual")."""
GIGE_BYTES_PER_S = 125e6
"""Gigabit Ethernet's 1 Gb/s (IEEE 802.3ab) in bytes per second; protocol overhead ignored."""
TRANSFER_S = MC1324_FRAME_BYTES / GIGE_BYTES_PER_S
"""10.5 ms: one full MC1324 frame over GigE."""
EXPOSURE_S = 0.010
"""10 ms: an assumption for a lab under indoor light (the paper gives no exposure)."""
PROCESSING_S = 0.005
"""5 ms: an assumption for threshold segmentation, connected components and moments of a 1.3 Mpx
frame on a 2014 PC (the paper gives no figure)."""
FRAME_RATE_HZ = 30.0
"""30 fps: video rate, an assumption (the paper names the camera, not the rate it ran at)."""
DEFAULT_DELAY_S = EXPOSURE_S / 2 + TRANSFER_S + PROCESSING_S
"""20.5 ms from the exposure's midpoint to usable features: half the exposure, the transfer and the
processing above."""
BLUR_STEP_PX = 1.0
"""Sub-renders of an exposure are taken so that the image moves at most this much between two
(pixels; v2e's bound on the motion between frames it interpolates, Hu et al. 2021)."""


@dataclass(frozen=True)
class FrameCameraConfig:
    """The frame camera's pipeline (see the module docstring): ``frame_rate_hz`` (Hz),
    ``exposure_s`` (s, at most one frame period), ``delay_s`` (s, exposure midpoint → features
    usable by the servo; at least half the exposure, since a frame exists only once its exposure
    has ended), ``blur_step_px`` (px, the image motion allowed between two sub-renders of an
    exposure)."""

    frame_rate_hz: float = FRAME_RATE_HZ
    exposure_s: float = EXPOSURE_S
    delay_s: float = DEFAULT_DELAY_S
    blur_step_px: float = BLUR_STEP_PX

    def __post_init__(self) -> None:
        def finite(v) -> bool:
            return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)

        if not (finite(self.frame_rate_hz) and 0 < self.frame_rate_hz <= 1000):
            raise ValueError(f"FrameCameraConfig.frame_rate_hz must be in (0, 1000] Hz, got {self.frame_rate_hz!r}")
        period = 1.0 / self.frame_rate_hz
        if not (finite(self.exposure_s) and 0 < self.exposure_s <= period + 1e-12):
            raise ValueError(
                f"FrameCameraConfig.exposure_s must be in (0, {period:.4g}] s (one frame period at "
                f"{self.frame_rate_hz:g} Hz), got {self.exposure_s!r}"
            )
        if not (finite(self.delay_s) and self.exposure_s / 2 - 1e-12 <= self.delay_s <= 1.0):
            raise ValueError(
                f"FrameCameraConfig.delay_s (exposure midpoint → features) must be in "
                f"[{self.exposure_s / 2:.4g}, 1] s: at least half the exposure "
                f"({self.exposure_s * 1e3:g} ms), since a frame exists only once exposed; got {self.delay_s!r}"
            )
        if not (finite(self.blur_step_px) and self.blur_step_px > 0):
            raise ValueError(f"FrameCameraConfig.blur_step_px must be > 0 px, got {self.blur_step_px!r}")

    @property
    def period_s(self) -> float:
        """One frame period (s)."""
        return 1.0 / self.frame_rate_hz

    @property
    def delay_frames(self) -> float:
        """The delay in frame periods."""
        return self.delay_s * self.frame_rate_hz


@dataclass(frozen=True)
class Frame:
    """A finished exposure: ``image`` (H, W, 3) uint8, the mean scene over the exposure;
    ``mid_s`` its exposure midpoint, ``ready_s`` when its features can drive the servo (s);
    ``renders``: how many sub-renders it averages."""

    index: int
    image: np.ndarray
    mid_s: float
    ready_s: float
    renders: int


class FrameExposure:
    """Accumulates the sub-renders of the frame camera's exposures as the loop's time goes on.

    Ask :meth:`wants_render` once per loop step (time ``t_s``, with the image motion in px since the
    last sub-render) and :meth:`add` the render when it says so: it wants one when an exposure
    begins, when the image has moved ``blur_step_px`` since the last sub-render, and when the
    exposure ends; :meth:`add` returns the finished :class:`Frame` at the step that ends it (else
    None). :meth:`evservo.loop.frame_source.FrameSource.observe` does both for the loop. Sub-renders are weighted by the
    share of the exposure each one stands for (half-way to its neighbours).
    """

    def __init__(self, config: FrameCameraConfig, step_s: float) -> None:
        self.config, self.step_s = config, step_s
        self._k = 0
        self._samples: list[tuple[float, np.ndarray]] = []

    def window(self, k: int) -> tuple[float, float]:
        """Start and end (s) of frame ``k``'s exposure."""
        start = k * self.config.period_s
        return start, start + self.config.exposure_s

    def current_window(self) -> tuple[float, float]:
        """Start and end (s) of the exposure in progress or next."""
        return self.window(self._k)

    def wants_render(self, t_s: float, moved_px: float) -> bool:
        """Whether the step at ``t_s`` should render: the exposure of the current frame covers it
        and it begins or ends the exposure or the image moved a blur step."""
        start, end = self.window(self._k)
        half = 0.5 * self.step_s
        if t_s < start - half:
            return False
        first = not self._samples
        last = t_s >= end - half
        return first or last or moved_px >= self.config.blur_step_px

    def skip_to(self, t_s: float) -> None:
        """Drop any exposure in progress and start with the next frame after ``t_s`` (the camera is
        not needed now)."""
        self._samples.clear()
        while self.window(self._k)[0] < t_s - 0.5 * self.step_s:
            self._k += 1

    def add(self, t_s: float, image: np.ndarray) -> Frame | None:
        """Take a sub-render at ``t_s``; returns the frame when this step ends its exposure."""
        start, end = self.window(self._k)
        self._samples.append((t_s, np.asarray(image, dtype=np.float32)))
        if t_s < end - 0.5 * self.step_s:
            return None
        frame = self._finish(start, end)
        self._k += 1
        self._samples = []
        return frame

    def _finish(self, start: float, end: float) -> Frame:
        times = np.array([s[0] for s in self._samples])
        bounds = np.concatenate(([start], 0.5 * (times[1:] + times[:-1]), [end]))
        weights = np.clip(np.diff(bounds), 0.0, None)
        weights = weights / weights.sum() if weights.sum() > 0 else np.full(times.size, 1.0 / times.size)
        mean = weights[0] * self._samples[0][1]  # float64: the weights' type; summed in place, in order
        for w, (_, img) in zip(weights[1:], self._samples[1:]):
            mean += w * img
        np.rint(mean, out=mean)
        image = np.clip(mean, 0, 255, out=mean).astype(np.uint8)
        mid = 0.5 * (start + end)
        return Frame(self._k, image, mid, mid + self.config.delay_s, len(self._samples))
