"""The race presets, headless through the app's own race loop: each arm's first command toward the target
(ms after the onset), who answered first, and each arm's largest image error (px) and whether it lost the
target, over the sudden start's first ``--after`` s past the onset (docs/results.md, "Race mode").
``--defaults``: the races the app's Race control runs without a preset instead, each pair on each sudden
start at the scenario's own settings (an arm on another source than the settings' runs its own gain).

    PYTHONPATH=. .venv/bin/python scripts/measure_presets.py [--after 1.0] [--defaults]
"""

from __future__ import annotations

import argparse

from evservo_app.race.loop import RACE_PAIRS
from evservo_app.race.plan import LoopPlan, build_loop
from evservo_app.race.presets import PRESETS

SCENARIOS = ("sudden-start", "sudden-start-textured")


def gain(settings) -> float:
    """The gain (1/s) an arm runs: λ classical on the frame camera, λ on an event source."""
    return settings.lambda_classical_per_s if settings.mode == "classical" else settings.lambda_per_s


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--after", type=float, default=1.0, help="simulated s past the onset (default 1.0)")
    ap.add_argument("--defaults", action="store_true", help="the races without a preset, at the scenario's settings")
    args = ap.parse_args()
    head = "| race | λ A / B (1/s) | A first toward (ms) | B first toward (ms) | largest error A / B (px)"
    print(head + " | verdict |")
    print("|---|---|---|---|---|---|")
    if args.defaults:
        runs = [(f"{sc}: {race}", sc, LoopPlan(race=race), None) for sc in SCENARIOS for race in RACE_PAIRS]
    else:
        runs = [(p.name, p.scenario, p.plan, p) for p in PRESETS]
    for name, scenario, plan, preset in runs:
        loop = build_loop(scenario, plan)
        try:
            if preset is not None:
                loop.apply(preset.settings(loop.settings))
            onset = loop.scenario.target.motion_onset_s
            while loop.a.snapshot.sim_time_s < onset + args.after:
                loop.step()
            r = loop.race
            first = ["–" if f is None else f"{f * 1e3:.0f}" for f in r.first_s]
            ea, eb = r.max_errors_px()
            verdict = r.verdict.replace("  \n", " · ")  # its two lines on one table row
            gains = "/".join(f"{gain(arm.settings):g}" for arm in (loop.a, loop.b))
            print(
                f"| {name} | {gains} | {r.labels[0]} {first[0]} | "
                f"{r.labels[1]} {first[1]} | {ea:.1f} / {eb:.1f} | {verdict} |"
            )
        finally:
            loop.close()


if __name__ == "__main__":
    main()
