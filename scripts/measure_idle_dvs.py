"""A DVS nothing needs, simulated or not (``ClosedLoop.dvs_when_idle``), in the same run, alternating rounds:
a classical sudden start headless (3 s, ``run_scenario(..., dvs_when_idle=True / False)``) and the default
race headless (2 s, "event tracker vs frame camera", its frame arm's DVS on / off). Prints each round's
real-time factor and largest error (equal both ways: the DVS does not touch the frame camera's path) and
the medians' ratio (docs/results.md, "Race mode").

    PYTHONPATH=. .venv/bin/python scripts/measure_idle_dvs.py [--rounds 4]
"""

from __future__ import annotations

import argparse
import statistics
import time

from evservo.loop import builtin
from evservo.runs.run import run_scenario
from evservo.runs.warmup import warm_up
from evservo_app.race.plan import LoopPlan, build_loop


def classical_rtf(dvs_when_idle: bool) -> tuple[float, float]:
    sc = builtin("sudden-start").with_overrides(mode="classical")
    s = run_scenario(sc, duration_s=3.0, dvs_when_idle=dvs_when_idle).summary
    return s["rtf"], s["max_error_px"]


def race_rtf(dvs_when_idle: bool) -> tuple[float, float]:
    loop = build_loop("sudden-start", LoopPlan(race="event tracker vs frame camera"))
    loop.b.dvs_when_idle = dvs_when_idle
    try:
        t = time.perf_counter()
        for _ in range(2000):
            loop.step()
        return 2.0 / (time.perf_counter() - t), max(loop.race.max_errors_px())
    finally:
        loop.close()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=4, help="alternating rounds per case (default 4)")
    args = ap.parse_args()
    warm_up()
    for name, fn in (("classical headless", classical_rtf), ("race headless", race_rtf)):
        rtf = {True: [], False: []}
        for k in range(args.rounds):
            for flag in (True, False):
                r, err = fn(flag)
                rtf[flag].append(r)
                print(f"{name} round {k}: DVS {'on ' if flag else 'off'} RTF {r:.3f}, largest error {err:.4f} px")
        on, off = statistics.median(rtf[True]), statistics.median(rtf[False])
        print(f"{name}: median RTF DVS on {on:.2f}, off {off:.2f}, ratio {off / on:.2f}")


if __name__ == "__main__":
    main()
