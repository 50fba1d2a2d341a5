#!/usr/bin/env python3
"""A small set of sudden starts judged by both stability rules, one process, one run at a time.

    PYTHONPATH=. .venv/bin/python scripts/stability_rules.py [--gains 4,16,60] [--seed 0] [--speed 0.3]
                                                           [--out runs/stability-rules.json]

The AVF and the event tracker (``mode = "events"``) on both robot tops and the frame camera
(``mode = "classical"``, the model's pipeline, two-tone top), each at ``--gains`` (1/s), at the gain
sweeps' conditions (``--speed`` m/s, 5 m/s², 2.5 s past the onset: evservo/reproduce/params.py). One
line per run: stable under the oscillation rule and under the old reversal rule
(:func:`evservo.runs.gains.stable`), the figures each is decided on, the max and RMS image error and
the toward-the-target latencies; then, per configuration, the gain each rule picks
(:func:`evservo.runs.gains.pick`). A measurement for a report, not the map: one seed only.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from evservo.loop import BUILTIN
from evservo.runs.gains import STABILITY_RULES, pick, stable
from evservo.runs.run import run_scenario

TOPS = {"two_tone": "sudden-start", "textured": "sudden-start-textured"}
SWEEP_PAST_ONSET_S = 2.5
"""Seconds simulated after the onset (the crossover sweep's ``sweep_duration_s``)."""
KEYS = (
    "lost",
    "oscillating",
    "oscillation_px",
    "oscillation_growth",
    "oscillation_hz",
    "camera_reversals",
    "max_error_px",
    "rms_error_px",
    "command_latency_s",
    "first_toward_command_s",
    "toward_2mm_s",
    "backward_excursion_mm",
)


def configs() -> list[tuple[str, str, str, str]]:
    """(name, top, mode, source) of every configuration of the set."""
    out = [(f"{src}/{top}", top, "events", src) for src in ("avf", "tracker") for top in TOPS]
    return out + [("frames/two_tone", "two_tone", "classical", "avf")]


def one_run(top: str, mode: str, source: str, gain: float, seed: int, speed: float) -> dict:
    sc = BUILTIN[TOPS[top]](speed, 5.0)
    g = {"lambda_classical_per_s": gain} if mode == "classical" else {"lambda_per_s": gain}
    sc = sc.with_overrides(
        mode=mode, source=source, seed=seed, duration_s=sc.target.motion_onset_s + SWEEP_PAST_ONSET_S, **g
    )
    s = run_scenario(sc).summary
    return {"gain_per_s": gain, **{k: s[k] for k in KEYS}}


def _f(v, nd=1):
    return "–" if v is None else (str(v) if isinstance(v, bool | int) else f"{v:.{nd}f}")


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--gains", default="4,16,60", help="comma-separated gains (1/s)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--speed", type=float, default=0.3, help="the robot's top speed (m/s)")
    ap.add_argument("--out", type=Path, default=Path("runs/stability-rules.json"))
    args = ap.parse_args(argv)
    gains = [float(g) for g in args.gains.split(",")]
    res = {}
    for name, top, mode, source in configs():
        rows = []
        for g in gains:
            r = one_run(top, mode, source, g, args.seed, args.speed)
            rows.append(r)
            ms = {k: None if r[k] is None else 1e3 * r[k] for k in ("first_toward_command_s", "toward_2mm_s")}
            print(
                f"{name:18s} λ={g:5g}  osc-rule {'stable' if stable(r, rule='oscillation') else 'UNSTABLE':8s} "
                f"(osc {_f(r['oscillation_px'], 2)} px, growth {_f(r['oscillation_growth'], 2)}, "
                f"{_f(r['oscillation_hz'])} Hz)  rev-rule {'stable' if stable(r, rule='reversals') else 'UNSTABLE':8s} "
                f"(rev {r['camera_reversals']})  lost {r['lost']}  max {_f(r['max_error_px'])} px  "
                f"rms {_f(r['rms_error_px'])} px  toward-cmd {_f(ms['first_toward_command_s'], 0)} ms  "
                f"2mm {_f(ms['toward_2mm_s'], 0)} ms  back {_f(r['backward_excursion_mm'], 2)} mm",
                flush=True,
            )
        picks = {rule: pick(rows, "gain_per_s", rule=rule) for rule in STABILITY_RULES}
        for rule, p in picks.items():
            print(
                f"{name:18s} picked by {rule:11s}: λ = {p['gain']}  max {_f(p['max_error_px'])} px  "
                f"rms {_f(p['rms_error_px'])} px"
            )
        res[name] = {"runs": rows, "picks": picks}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(
        json.dumps({"gains": gains, "seed": args.seed, "speed_m_s": args.speed, "configs": res}, indent=2)
    )
    return res


if __name__ == "__main__":
    main()
