#!/usr/bin/env python3
"""Offline λ sweep for the sudden start: the highest gain at which each mode stays stable.

    .venv/bin/python scripts/sweep_lambda.py [--speed 0.3] [--jobs 2] [--scenario sudden-start]

Stable = the target is never lost and the camera's velocity turns round
at most four times (evservo.runs.run.velocity_reversals: overshoots at the start and the stop are
allowed, a sustained oscillation is not).
Each mode runs with its own sensor rate and latency: classical on the 30 Hz frame camera with
one frame of latency; events/auto on the DVS packets (125 Hz), auto with the classical stage
at the classical mode's best gain. Prints one line per run and the chosen gains.
"""

from __future__ import annotations

import argparse
import json
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from evservo.loop import builtin  # noqa: E402
from evservo.runs.run import run_scenario  # noqa: E402

GRID = (4, 8, 12, 16, 20, 25, 30, 40, 60)
MAX_REVERSALS = 4


def one(job):
    mode, lam, lam_c, speed, scenario = job
    sc = builtin(scenario).with_overrides(mode=mode, speed_m_s=speed, lambda_per_s=lam, lambda_classical_per_s=lam_c)
    s = run_scenario(sc, speed_m_s=speed).summary
    stable = (not s["lost"]) and s["camera_reversals"] <= MAX_REVERSALS
    return {
        "mode": mode,
        "lambda": lam if mode != "classical" else lam_c,
        "stable": stable,
        "lost": s["lost"],
        "reversals": s["camera_reversals"],
        "max_error_px": round(s["max_error_px"], 1),
        "rms_error_px": round(s["rms_error_px"], 1),
        "latency_s": s["response_latency_s"],
    }


def highest_stable(rows):
    """The highest grid gain below the first unstable one."""
    best = None
    for r in sorted(rows, key=lambda r: r["lambda"]):
        if not r["stable"]:
            break
        best = r["lambda"]
    return best


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--speed", type=float, default=0.3)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--scenario", default="sudden-start", help="a built-in scenario (e.g. sudden-start-textured)")
    a = ap.parse_args()
    with ProcessPoolExecutor(a.jobs) as ex:
        classical = list(ex.map(one, [("classical", 20.0, lam, a.speed, a.scenario) for lam in GRID]))
        lam_c = highest_stable(classical)
        events = list(ex.map(one, [(m, lam, lam_c, a.speed, a.scenario) for m in ("events", "auto") for lam in GRID]))
    rows = classical + events
    for r in rows:
        print(json.dumps(r))
    best = {m: highest_stable([r for r in rows if r["mode"] == m]) for m in ("classical", "events", "auto")}
    print("highest stable lambda per mode:", best)


if __name__ == "__main__":
    main()
