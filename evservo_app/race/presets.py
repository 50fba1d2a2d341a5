"""Presets for the crossover: a scenario, stage 2's source, a race pair, a latency budget and the gains.

Named by their conditions (robot top, frame pipeline), not by a winner: which arm answers first is
what the race then shows. The gains are each configuration's highest stable ones in the map's λ sweep
(``evservo reproduce --only crossover``, docs/results.md Table 5.1: sudden start at 0.3 m/s, 5 m/s², four
seeds, grid 1…90 /s, stability by oscillation of the true image error, the servo of issue 18), so that
each arm runs the servo built for its sensor: the event tracker 90 /s (the grid's top), the AVF 4 /s on
the two-tone top and 8 /s on the textured one, the frame camera 16, 16, 8 /s at 1, 2, 3 frames of delay
at 30 fps. The race also runs each arm's own default rotation rule and joint-limit scaling.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from evservo.loop import LoopSettings
from evservo.loop.gains import SOURCE_GAIN_PER_S
from evservo.world import frame_camera as fc

from .budget import LatencyBudget, frames_delay
from .loop import RACE_PAIRS
from .plan import LoopPlan

FRAME_GAIN_PER_S = {1: 16.0, 2: 16.0, 3: 8.0}
"""The frame camera's highest stable gain (1/s) at 1, 2, 3 frames of delay, 30 fps (the map's sweep, Table 5.1)."""


@dataclass(frozen=True)
class Preset:
    """``scenario`` (built-in name), ``source`` of stage 2, ``race`` (a RACE_PAIRS name), ``budget``,
    ``lambda_per_s`` (event gain, 1/s) and ``lambda_classical_per_s`` (frame gain, 1/s)."""

    name: str
    scenario: str
    source: str
    race: str
    budget: LatencyBudget
    lambda_per_s: float
    lambda_classical_per_s: float

    def __post_init__(self) -> None:
        if self.race not in RACE_PAIRS:
            raise ValueError(f"Preset.race must be one of {tuple(RACE_PAIRS)}, got {self.race!r}")

    @property
    def plan(self) -> LoopPlan:
        return LoopPlan(budget=self.budget, race=self.race)

    def settings(self, base: LoopSettings) -> LoopSettings:
        """``base`` (the scenario's own settings) with this preset's source and gains."""
        return replace(
            base,
            source=self.source,
            lambda_per_s=self.lambda_per_s,
            lambda_classical_per_s=self.lambda_classical_per_s,
            forced_stage=None,
        )


def _frames(n: int) -> LatencyBudget:
    return LatencyBudget(
        frame_rate_hz=fc.FRAME_RATE_HZ, exposure_ms=fc.EXPOSURE_S * 1e3, delay_ms=frames_delay(n, fc.FRAME_RATE_HZ)
    )


PRESETS: tuple[Preset, ...] = (
    Preset(
        "textured top, 3-frame camera (30 fps)",
        "sudden-start-textured",
        "tracker",
        "event tracker vs frame camera",
        _frames(3),
        SOURCE_GAIN_PER_S[("tracker", "textured")],
        FRAME_GAIN_PER_S[3],
    ),
    Preset(
        "textured top, 1-frame camera (30 fps)",
        "sudden-start-textured",
        "avf",
        "AVF vs frame camera",
        _frames(1),
        SOURCE_GAIN_PER_S[("avf", "textured")],
        FRAME_GAIN_PER_S[1],
    ),
    Preset(
        "two-tone top, 1-frame camera (30 fps)",
        "sudden-start",
        "avf",
        "AVF vs frame camera",
        _frames(1),
        SOURCE_GAIN_PER_S[("avf", "two_tone")],
        FRAME_GAIN_PER_S[1],
    ),
)
PRESET_BY_NAME = {p.name: p for p in PRESETS}
