"""A servo's highest stable gain from a sweep of runs over gains (and seeds).

The rule: a run is *stable* when the target is never lost and the camera's velocity turns round at
most ``max_reversals`` times (:func:`evservo.runs.run.velocity_reversals`: an overshoot at the start
and at the stop is allowed, a sustained oscillation is not). A gain is stable when every seed's run
at it is stable. The chosen gain is the highest stable grid gain whose next lower grid gain is stable
too (the lowest needs only itself): one lucky seed or one lucky gain between unstable ones is not
chosen. None when no gain qualifies.
"""

from __future__ import annotations

from collections import defaultdict

MAX_REVERSALS = 4
"""Velocity reversals a stable run may show (an assumption: 0–1 is a damped servo, overshoots at the
start and the stop add one each; more is an oscillation)."""


def stable(summary: dict, max_reversals: int = MAX_REVERSALS) -> bool:
    """Whether one run (its summary: ``lost``, ``camera_reversals``) is stable."""
    return (not summary["lost"]) and summary["camera_reversals"] <= max_reversals


def stable_by_gain(rows: list[dict], gain_key: str, max_reversals: int = MAX_REVERSALS) -> dict[float, bool]:
    """``gain → every run at that gain is stable`` over ``rows`` (summaries with ``gain_key``)."""
    by_gain: dict[float, list[bool]] = defaultdict(list)
    for r in rows:
        by_gain[float(r[gain_key])].append(stable(r, max_reversals))
    return {g: all(v) for g, v in sorted(by_gain.items())}


def highest_stable(rows: list[dict], gain_key: str, max_reversals: int = MAX_REVERSALS) -> float | None:
    """The gain the rule of the module docstring picks from ``rows`` (one or more seeds per gain)."""
    ok = stable_by_gain(rows, gain_key, max_reversals)
    gains = list(ok)
    best = None
    for i, g in enumerate(gains):
        if ok[g] and (i == 0 or ok[gains[i - 1]]):
            best = g
    return best
