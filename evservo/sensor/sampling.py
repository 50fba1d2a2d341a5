"""How often the simulated DVS samples the rendered scene: adaptive, as in ESIM.

A simulated DVS sees the scene only at the render times; between them its log intensity is a
straight line. ESIM (Rebecq, Gehrig & Scaramuzza 2018, "ESIM: an Open Event Camera Simulator")
picks the sampling times so that no pixel moves more than a fraction of a pixel between two
renders; v2e upsamples to at most one pixel per frame. Here each packet (one control period,
``1 / dvs_rate_hz``) is cut into ``n`` equal samples, ``n`` chosen from the largest image motion
over the packet so that it moves at most ``max_motion_px`` per sample, with samples no longer
than ``max_period_s`` and no shorter than ``min_period_s``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

MAX_MOTION_PX = 0.5
"""ESIM's bound on the image motion between two renders (px)."""
MAX_PERIOD_S = 1e-3
"""1 ms: DVS drivers hand over 1 ms packets (libcaer, jAER), so at least one sample per packet of that length."""
MIN_PERIOD_S = 1e-4
"""0.1 ms: the finest sample (an assumption bounding the cost: 10 renders per 1 ms packet)."""


@dataclass(frozen=True)
class DVSSamplingConfig:
    """Adaptive sampling of the scene for the DVS model: ``max_motion_px`` (px per sample),
    ``max_period_s`` and ``min_period_s`` (s, the longest and shortest sample)."""

    max_motion_px: float = MAX_MOTION_PX
    max_period_s: float = MAX_PERIOD_S
    min_period_s: float = MIN_PERIOD_S

    def __post_init__(self) -> None:
        if not (math.isfinite(self.max_motion_px) and self.max_motion_px > 0):
            raise ValueError(f"DVSSamplingConfig.max_motion_px must be > 0 px, got {self.max_motion_px!r}")
        if not (1e-6 <= self.min_period_s <= self.max_period_s <= 0.1):
            raise ValueError(
                f"DVSSamplingConfig needs 1e-6 <= min_period_s <= max_period_s <= 0.1 s, got "
                f"min_period_s={self.min_period_s!r}, max_period_s={self.max_period_s!r}"
            )


def samples_per_packet(motion_px: float, packet_s: float, cfg: DVSSamplingConfig) -> int:
    """How many equal samples cut a packet of ``packet_s`` seconds in which the image moves at most
    ``motion_px`` pixels (the rule of the module docstring); at least 1."""
    if not (packet_s > 0 and math.isfinite(packet_s)):
        raise ValueError(f"packet_s must be a positive duration (s), got {packet_s!r}")
    fewest = math.ceil(packet_s / cfg.max_period_s - 1e-9)
    most = max(fewest, math.floor(packet_s / cfg.min_period_s + 1e-9))
    by_motion = math.ceil(motion_px / cfg.max_motion_px - 1e-9) if motion_px > 0 else 1
    return int(min(max(fewest, by_motion, 1), most))
