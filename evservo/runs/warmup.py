"""Compile every numba kernel a closed-loop run uses (or load it from numba's on-disk cache) before
anyone waits for it: ``evservo warmup``, which ``make demo`` runs before it starts the app.

With an empty cache the kernels compile on first use, inside the first run: the app's first sudden
start froze at t ≈ 0.84 s, where stage 2 first runs the AVF, for more than 10 s (issue 21). Two short
headless sudden starts reach every kernel: ``auto`` with the AVF (filter, transitions, clusters, AVF,
the stage machine's switch) and ``events`` with the event tracker. The kernels are ``cache=True``, so
the compiled code is kept beside the sources and a second warm-up only loads it.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

WARMUP_RUNS = (("auto", "avf"), ("events", "tracker"))
"""(mode, stage-2 source) of the warm-up runs: together they call every kernel of the loop."""
WARMUP_DURATION_S = 1.2
"""Simulated seconds of each warm-up run: past the sudden start's onset (0.5 s) and its switch to
stage 2 (about 0.84 s at the default speed), where the AVF and the tracker first run."""


@dataclass(frozen=True)
class WarmupRun:
    """One warm-up run: its ``mode`` and ``source``, the stages it reached and its wall time (s)."""

    mode: str
    source: str
    stages: tuple[int, ...]
    wall_s: float


def warm_up() -> list[WarmupRun]:
    """Run :data:`WARMUP_RUNS` headless for :data:`WARMUP_DURATION_S` each; what each did."""
    from ..loop import builtin
    from .run import run_scenario

    out = []
    for mode, source in WARMUP_RUNS:
        t0 = time.perf_counter()
        sc = builtin("sudden-start").with_overrides(mode=mode, source=source, duration_s=WARMUP_DURATION_S)
        result = run_scenario(sc)
        stages = tuple(sorted({int(s) for s in result.trace["stage"]}))
        out.append(WarmupRun(mode, source, stages, time.perf_counter() - t0))
    return out
