#!/usr/bin/env python3
"""The estimator on against off, in the loop, at the same gain: the figures of docs/results.md.

    PYTHONPATH=. .venv/bin/python scripts/compare_estimator.py [--speed 0.3] [--seed 0]
        [--runs events:avf:8 events:tracker:8 classical:avf:30] [--duration 3.0]

For each run (``mode:source:lambda``, λ in 1/s for both stages) on the sudden start, four settings:
feed-forward off or on, each with ``estimator`` "none" (the features as measured; the low-pass
feed-forward) or "kalman" (:mod:`evservo.control.target_estimate`, its default parameters). Prints one
line each: lost, max and RMS image error of the true centre (DVS px), the oscillation verdict and its
amplitude (:mod:`evservo.runs.stability`), and over the servoing steps from the motion onset the
fraction without measured features and the fraction bridged by the prediction.
"""

from __future__ import annotations

import argparse

from evservo.loop import load_scenario
from evservo.runs.run import run_scenario


def row(summary: dict, label: str) -> str:
    s = summary

    def f(v, fmt):
        return "-" if v is None else format(v, fmt)

    return (
        f"{label:<34} lost={str(s['lost']):<5} max={f(s['max_error_px'], '5.1f')} px "
        f"rms={f(s['rms_error_px'], '5.1f')} px oscillating={str(s['oscillating']):<5} "
        f"amp={f(s['oscillation_px'], '4.1f')} px no_features={f(s['no_features_fraction'], '.3f')} "
        f"bridged={f(s['bridged_fraction'], '.3f')}"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--speed", type=float, default=0.3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--duration", type=float, default=None)
    ap.add_argument("--runs", nargs="+", default=["events:avf:8", "events:tracker:8", "classical:avf:30"])
    ap.add_argument("--feedforward", choices=("both", "on", "off"), default="both")
    args = ap.parse_args()
    base = load_scenario("sudden-start").with_overrides(speed_m_s=args.speed, seed=args.seed, duration_s=args.duration)
    ffs = {"both": (False, True), "on": (True,), "off": (False,)}[args.feedforward]
    for spec in args.runs:
        mode, source, lam = spec.split(":")
        for ff in ffs:
            for est in ("none", "kalman"):
                sc = base.with_overrides(
                    mode=mode,
                    source=source,
                    lambda_per_s=float(lam),
                    lambda_classical_per_s=float(lam),
                    feedforward=ff,
                    estimator=est,
                )
                label = f"{spec} ff={'on' if ff else 'off'} est={est}"
                print(row(run_scenario(sc).summary, label), flush=True)


if __name__ == "__main__":
    main()
