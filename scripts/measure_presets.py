"""The race presets, headless through the app's own race loop: each arm's first command toward the target
(ms after the onset), who answered first, and each arm's largest image error (px) and whether it lost the
target, over the sudden start's first ``--after`` s past the onset (docs/results.md, "Race mode").

    PYTHONPATH=. .venv/bin/python scripts/measure_presets.py [--after 1.0]
"""

from __future__ import annotations

import argparse

from evservo_app.race.plan import build_loop
from evservo_app.race.presets import PRESETS


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--after", type=float, default=1.0, help="simulated s past the onset (default 1.0)")
    args = ap.parse_args()
    head = "| preset | λ events / frames (1/s) | A first toward (ms) | B first toward (ms) | largest error A / B (px)"
    print(head + " | verdict |")
    print("|---|---|---|---|---|---|")
    for p in PRESETS:
        loop = build_loop(p.scenario, p.plan)
        try:
            loop.apply(p.settings(loop.settings))
            onset = loop.scenario.target.motion_onset_s
            while loop.a.snapshot.sim_time_s < onset + args.after:
                loop.step()
            r = loop.race
            first = ["–" if f is None else f"{f * 1e3:.0f}" for f in r.first_s]
            ea, eb = r.max_errors_px()
            verdict = r.verdict.replace("  \n", " · ")  # its two lines on one table row
            print(
                f"| {p.name} | {p.lambda_per_s:g} / {p.lambda_classical_per_s:g} | {r.labels[0]} {first[0]} | "
                f"{r.labels[1]} {first[1]} | {ea:.1f} / {eb:.1f} | {verdict} |"
            )
        finally:
            loop.close()


if __name__ == "__main__":
    main()
