"""A servo's highest stable gain from a sweep of runs over gains (and seeds).

The rule: a run is *stable* when the target is never lost and, under the default rule
``"oscillation"``, its true image error does not oscillate (the summary's ``oscillating``:
:mod:`evservo.runs.stability`, the target's start and stop windows left out), or, under the old rule
``"reversals"``, the camera's velocity turns round at most ``max_reversals`` times
(:func:`evservo.runs.run.velocity_reversals`; kept so that a report can show both). Either rule applies
to every source alike, the frame camera included. A gain is stable when every seed's run at it is
stable. The chosen gain is the highest stable grid gain whose next lower grid gain is stable too (the
lowest needs only itself): one lucky seed or one lucky gain between unstable ones is not chosen. None
when no gain qualifies. :func:`pick` gives the chosen gain with the max and RMS image error of its runs.
"""

from __future__ import annotations

import math
from collections import defaultdict

MAX_REVERSALS = 4
"""Velocity reversals a stable run may show under the old rule (an assumption: 0–1 is a damped servo,
overshoots at the start and the stop add one each; more is an oscillation)."""
STABILITY_RULES = ("oscillation", "reversals")
"""The stability rules: the oscillation of the true image error (default), or the old count of the
camera's velocity reversals."""
DEFAULT_RULE = STABILITY_RULES[0]


def check_rule(rule: str) -> str:
    """``rule`` when it is one of :data:`STABILITY_RULES`, else a clear error."""
    if rule not in STABILITY_RULES:
        raise ValueError(f"stability rule must be one of {', '.join(STABILITY_RULES)}, got {rule!r}")
    return rule


def stable(summary: dict, max_reversals: int = MAX_REVERSALS, rule: str = DEFAULT_RULE) -> bool:
    """Whether one run (its summary: ``lost`` and ``oscillating`` or ``camera_reversals``) is stable."""
    check_rule(rule)
    if summary["lost"]:
        return False
    if rule == "reversals":
        return summary["camera_reversals"] <= max_reversals
    if "oscillating" not in summary:
        raise KeyError(
            "this run's summary has no 'oscillating' (made before the oscillation rule): run it again, "
            "or pick with rule='reversals'"
        )
    verdict = summary["oscillating"]
    if verdict is None or (isinstance(verdict, float) and math.isnan(verdict)):  # a table's missing value
        raise ValueError(
            "this run's oscillation was not judged (oscillating is None: the run ends before its settle time "
            "and one segment after the target's start); lengthen the sweep's runs or pick with rule='reversals'"
        )
    return not bool(verdict)


def stable_by_gain(
    rows: list[dict], gain_key: str, max_reversals: int = MAX_REVERSALS, rule: str = DEFAULT_RULE
) -> dict[float, bool]:
    """``gain → every run at that gain is stable`` over ``rows`` (summaries with ``gain_key``)."""
    by_gain: dict[float, list[bool]] = defaultdict(list)
    for r in rows:
        by_gain[float(r[gain_key])].append(stable(r, max_reversals, rule))
    return {g: all(v) for g, v in sorted(by_gain.items())}


def highest_stable(
    rows: list[dict], gain_key: str, max_reversals: int = MAX_REVERSALS, rule: str = DEFAULT_RULE
) -> float | None:
    """The gain the rule of the module docstring picks from ``rows`` (one or more seeds per gain)."""
    ok = stable_by_gain(rows, gain_key, max_reversals, rule)
    gains = list(ok)
    best = None
    for i, g in enumerate(gains):
        if ok[g] and (i == 0 or ok[gains[i - 1]]):
            best = g
    return best


def pick(rows: list[dict], gain_key: str, max_reversals: int = MAX_REVERSALS, rule: str = DEFAULT_RULE) -> dict:
    """The chosen gain and its runs' image error: ``gain`` (1/s, None when none qualifies), ``rule``,
    ``max_error_px`` (the largest over its seeds), ``rms_error_px`` (the RMS over its seeds of their RMS
    errors: the whole sweep's RMS when every run has the same length), ``runs`` (seeds at that gain)."""
    g = highest_stable(rows, gain_key, max_reversals, rule)
    at = [r for r in rows if g is not None and float(r[gain_key]) == g]
    mx = [r["max_error_px"] for r in at if r.get("max_error_px") is not None]
    rms = [r["rms_error_px"] for r in at if r.get("rms_error_px") is not None]
    return {
        "gain": g,
        "rule": rule,
        "max_error_px": max(mx) if mx else None,
        "rms_error_px": math.sqrt(sum(v * v for v in rms) / len(rms)) if rms else None,
        "runs": len(at),
    }
