"""Each event source's own IBVS gain: the one a run gets when it names a source and no λ.

Stage 2's gain λ (1/s) depends on the sensor behind it (its rate, its latency, its features' noise),
so each source runs the gain the map measured for it: the highest stable gain of the map's λ sweep
(``evservo reproduce --only crossover``, docs/results.md Table 5.1: sudden start at 0.3 m/s, 5 m/s²,
seeds 0–3, grid 1…90 /s, stable = the true image error does not oscillate
(:func:`evservo.runs.stability.oscillation`), the gated rotation rule and split joint-limit
scaling). A run that names its λ keeps it. :meth:`evservo.loop.settings.LoopSettings.with_source` and
:func:`evservo.loop.overrides.follow_source` are the one rule by which a change of source (or of robot
top) carries its gain, used by the command line, sweeps, scenario files, the app's source control and
the race's arms alike.
"""

from __future__ import annotations

from ..control.stages import EVENT_SOURCES
from ..world.assets import ROBOT_TOPS

SOURCE_GAIN_PER_S: dict[tuple[str, str], float] = {
    ("avf", "two_tone"): 4.0,
    ("avf", "textured"): 8.0,
    ("tracker", "two_tone"): 90.0,
    ("tracker", "textured"): 90.0,
}
"""Stage 2's gain (1/s) per (source, robot top): the map's picked gains (Table 5.1, four seeds). The
tracker's 90 /s is the sweep grid's top, so it is a lower bound of its stable range, not its limit."""

FRAME_GAIN_PER_S = 30.0
"""The frame camera's gain (1/s) at its default pipeline (30 fps, 20.5 ms to the controller): the map's
pick for the model frame camera (Table 5.1), the same on both tops; the default of
:attr:`evservo.loop.settings.LoopSettings.lambda_classical_per_s`."""


def source_gain_per_s(source: str, robot_top: str) -> float:
    """The gain (1/s) stage 2 runs with ``source`` (one of EVENT_SOURCES) on ``robot_top`` (one of ROBOT_TOPS)."""
    if source not in EVENT_SOURCES:
        raise ValueError(f"source must be one of {EVENT_SOURCES}, got {source!r}")
    if robot_top not in ROBOT_TOPS:
        raise ValueError(f"robot_top must be one of {ROBOT_TOPS}, got {robot_top!r}")
    return SOURCE_GAIN_PER_S[(source, robot_top)]
