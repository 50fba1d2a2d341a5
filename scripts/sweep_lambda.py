#!/usr/bin/env python3
"""The stability sweep: each feature source's highest stable gain λ, per robot top and per frame delay.

    .venv/bin/python scripts/sweep_lambda.py [--out runs/sweep-lambda] [--workers 2] [--seeds 4] [--speed 0.3]
                                             [--rule oscillation|reversals]

On the sudden start at ``--speed`` (m/s), over the gains of :data:`GAINS` and ``--seeds`` seeds, through
the sweep engine (one Dask task per run, cached: a second call reuses every finished run):

- the event sources (``mode = "events"``; ``source`` "avf" and "tracker"), on both robot tops;
- the frame camera (``mode = "classical"``) at the default delay (20.5 ms from exposure midpoint to
  features) and at 1, 2 and 3 frame periods of its 30 fps, on the two-tone top (the frame camera
  segments both tops alike: tests/loop/test_textured.py).

The rule (:mod:`evservo.runs.gains`, ``--rule``): a gain is stable when no seed loses the target and no
seed's true image error oscillates (``oscillation``, default: :mod:`evservo.runs.stability`) or no seed's
camera velocity turns round more than four times (``reversals``, the old rule); the chosen gain is the
highest stable one whose next lower grid gain is stable too. Prints one line per configuration (the
chosen gain under both rules, with the max and RMS image error of its runs) and writes ``OUT/gains.json``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from evservo.loop.world_bounds import max_gain_per_s
from evservo.runs import Grid, read_table, run_sweep
from evservo.runs.gains import DEFAULT_RULE, MAX_REVERSALS, STABILITY_RULES, pick, stable_by_gain
from evservo.world.frame_camera import FRAME_RATE_HZ

GAINS = (1.0, 2.0, 4.0, 8.0, 12.0, 16.0, 20.0, 30.0, 40.0, 60.0, 90.0)
"""The λ grid (1/s)."""
FRAME_PERIOD_MS = 1000.0 / 30.0
FRAME_DELAYS_MS = (None, FRAME_PERIOD_MS, 2 * FRAME_PERIOD_MS, 3 * FRAME_PERIOD_MS)
"""The frame camera's delays swept (ms; None: the model's default, 20.5 ms)."""


def grids(speed: float, seeds: tuple[int, ...]) -> dict[str, Grid]:
    """The sweep's grids by configuration name."""
    out = {}
    for top, scenario in (("two_tone", "sudden-start"), ("textured", "sudden-start-textured")):
        for source in ("avf", "tracker"):
            out[f"events/{source}/{top}"] = Grid(
                scenario,
                axes={"lambda_per_s": list(GAINS)},
                seeds=seeds,
                fixed={"mode": "events", "source": source, "speed_m_s": speed},
            )
    for delay in FRAME_DELAYS_MS:
        fixed = {"mode": "classical", "speed_m_s": speed}
        if delay is not None:
            fixed["frame_camera.delay_s"] = delay / 1000.0
        name = "classical/default" if delay is None else f"classical/{delay / FRAME_PERIOD_MS:.0f}-frame"
        within = [g for g in GAINS if g <= max_gain_per_s(FRAME_RATE_HZ)]  # 30 fps admits λ ≤ 60 /s
        out[name] = Grid("sudden-start", axes={"lambda_classical_per_s": within}, seeds=seeds, fixed=fixed)
    return out


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("runs/sweep-lambda"), help="folder of the sweeps")
    ap.add_argument("--workers", type=int, default=2, help="local Dask workers")
    ap.add_argument("--seeds", type=int, default=4, help="seeds per gain (0, 1, ...)")
    ap.add_argument("--speed", type=float, default=0.3, help="the robot's top speed (m/s)")
    ap.add_argument("--rule", choices=STABILITY_RULES, default=DEFAULT_RULE, help="the stability rule of the pick")
    args = ap.parse_args(argv)
    chosen, picks = {}, {}
    for name, grid in grids(args.speed, tuple(range(args.seeds))).items():
        out = args.out / name.replace("/", "_")
        run_sweep(grid, out, workers=args.workers, progress=False, echo=lambda line: None)
        rows = read_table(out)
        key = "lambda_classical_per_s" if name.startswith("classical") else "lambda_per_s"
        ok = stable_by_gain(rows, key, MAX_REVERSALS, args.rule)
        picks[name] = {rule: pick(rows, key, MAX_REVERSALS, rule) for rule in STABILITY_RULES}
        chosen[name] = picks[name][args.rule]["gain"]
        flags = " ".join(f"{g:g}:{'ok' if v else '--'}" for g, v in ok.items())
        both = "  ".join(
            f"{rule}: λ = {v['gain']} (max {v['max_error_px']} px, rms {v['rms_error_px']} px)"
            for rule, v in picks[name].items()
        )
        print(f"{name:28s} {both}  ({args.rule}: {flags})")
    (args.out / "gains.json").write_text(
        json.dumps(
            {
                "speed_m_s": args.speed,
                "seeds": args.seeds,
                "rule": args.rule,
                "max_reversals": MAX_REVERSALS,
                "gains": chosen,
                "picks": picks,
            },
            indent=2,
        )
    )
    return chosen


if __name__ == "__main__":  # Dask's workers import this file again: the work stays under the guard
    main()
