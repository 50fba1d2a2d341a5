"""Section "When events win": the map's analysis, tables and heatmaps from the crossover runs.

Per cell (robot top, acceleration, frame pipeline, speed) and source: how many seeds kept the target,
the response latency (time to the first command asking the camera for 1 cm/s: ``command_latency_s``;
and the onset → 2 mm of camera motion: ``response_latency_s``) as median and min–max over the seeds,
the max error; and toward the target (issue 18: ``first_toward_command_s``, the first command with 1 cm/s
along the target's true direction of motion; ``toward_2mm_s``; ``backward_excursion_mm``). *Responds
first*: the source with the lowest median latency of its first command toward the target
(``first_toward_command_ms``; ``command_latency_ms`` for runs stored before it) among those that
responded in every seed (the hybrids are left out of that race: before the hand-over a hybrid is its
event source, so its first command is that source's); *holds*: every seed kept the target.

Two bounds beside every verdict (issue 18, item 5): the **arm's bound**, the highest camera speed the arm
held over 20 ms in any run of the map whatever its sensor (:func:`sustained_speed_m_s`; a start faster
than it can be followed only while the target is still in view, so a cell above it is marked); and **over what
"held" holds**: per speed, how far the target travels within the run and how long of it at full speed,
from the scenario's own path (the cruise is 0.45 m, so a fast start's "held" spans a short cruise).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from ..control.stages import EVENT_SOURCES
from .common import cell, md_table, save_figure, save_run_record
from .crossover import HYBRIDS, config_of, configs, scenario
from .params import CrossoverParams

TRACE_DIR = Path("traces") / "crossover"
SOURCE_LABELS = {
    "avf": "AVF (paper)",
    "tracker": "event tracker",
    "frames": "frame camera",
    "hybrid-avf": "hybrid: AVF → frames (paper's system)",
    "hybrid-tracker": "hybrid: tracker → frames",
}
HOLD_LETTERS = {"avf": "A", "tracker": "T", "frames": "F", "hybrid-avf": "a", "hybrid-tracker": "t"}
"""The map's letters for the sources that held in every seed (lower case: the hybrids)."""
WINNER_CODE = {"avf": 0, "tracker": 1, "frames": 2, None: 3}
WINNER_COLOURS = ("#2b7bba", "#3aa655", "#e08a1e", "#bbbbbb")


def _spread(values) -> dict:
    v = [x for x in values if x is not None]
    if not v:
        return {"median": None, "min": None, "max": None, "n": 0}
    return {"median": float(np.median(v)), "min": float(min(v)), "max": float(max(v)), "n": len(v)}


def _ms(runs: list[dict], key: str) -> dict:
    return _spread([None if r.get(key) is None else 1e3 * r[key] for r in runs])


def _source_cell(runs: list[dict]) -> dict:
    """The seeds' figures of one source in one cell; ``verdict_key`` names the latency that decides who
    responds first (toward the target when every run has it)."""
    toward = all("first_toward_command_s" in r for r in runs)
    verdict_s = "first_toward_command_s" if toward else "command_latency_s"
    cmd = [r[verdict_s] for r in runs]
    return {
        "verdict_key": "first_toward_command_ms" if toward else "command_latency_ms",
        "first_toward_command_ms": _ms(runs, "first_toward_command_s"),
        "toward_2mm_ms": _ms(runs, "toward_2mm_s"),
        "backward_excursion_mm": _spread([r.get("backward_excursion_mm") for r in runs]),
        "held": sum(not r["lost"] for r in runs),
        "seeds": len(runs),
        "command_latency_ms": _ms(runs, "command_latency_s"),
        "response_latency_ms": _spread(
            [None if r["response_latency_s"] is None else 1e3 * r["response_latency_s"] for r in runs]
        ),
        "max_error_px": _spread([r["max_error_px"] for r in runs]),
        "responded_every_seed": all(v is not None for v in cmd),
    }


ARM_BOUND_WINDOW_S = 0.02
"""The window over which the arm's bound averages the camera's speed (s): ten of the drive's 2 ms command
cycles, so that a step's jitter in the 1 ms trace is not taken for speed (an assumption of this report)."""


def sustained_speed_m_s(trace: dict, window_s: float = ARM_BOUND_WINDOW_S) -> float:
    """The camera's highest horizontal speed held over ``window_s`` (m/s): the largest displacement
    between two trace rows ``window_s`` apart, over that time."""
    t, xy = np.asarray(trace["time_s"], dtype=float), np.asarray(trace["camera_xy_m"], dtype=float)
    if t.size < 2 or t[-1] - t[0] < window_s:
        return 0.0
    j = np.searchsorted(t, t + window_s - 1e-9)
    ok = j < t.size
    i, j = np.nonzero(ok)[0], j[ok]
    return float(np.max(np.linalg.norm(xy[j] - xy[i], axis=1) / (t[j] - t[i])))


def target_span(p: CrossoverParams, speed_m_s: float, accel_m_s2: float, step_s: float = 1e-3) -> dict:
    """Over what a run at ``speed_m_s`` judges "held": the target's travel within the run (m) and the time
    it spends at its full speed there (s; speed ≥ 99 % of the top), sampled every ``step_s`` on the
    scenario's own path."""
    sc = scenario(configs(p)[0], speed_m_s, accel_m_s2, 0, 1.0, p.duration_s)
    path, onset = sc.target, sc.target.motion_onset_s
    t = np.arange(onset, sc.duration_s + step_s / 2, step_s)
    states = [path.state_at(x) for x in t]
    start = path.state_at(0.0)
    end = states[-1]
    at_top = sum(1 for st in states if st.speed_m_s >= 0.99 * speed_m_s)
    return {
        "travel_m": float(np.hypot(end.x_m - start.x_m, end.y_m - start.y_m)),
        "at_top_speed_s": at_top * step_s,
        "run_after_onset_s": float(sc.duration_s - onset),
    }


def analyse(p: CrossoverParams, value: dict, out_dir: Path) -> dict:
    """Results of the section (JSON-ready): gains, sweep, every run, the map's cells and its bounds."""
    records = {k: save_run_record(k, r, out_dir, TRACE_DIR) for k, r in value["runs"].items()}
    by_config = {config_of(r): r for r in records.values()}
    gains = value["gains"]
    hybrid_gains = value.get("hybrid_gains", {})
    cfgs = {c["name"]: c for c in configs(p)}
    hybrids = [c for c in cfgs.values() if "parts" in c and c["name"] in hybrid_gains]
    arm_bound = max((sustained_speed_m_s(r["trace"]) for r in value["runs"].values()), default=None)
    spans = {(a, v): target_span(p, v, a) for a in p.accels_m_s2 for v in p.speeds_m_s}
    cells = []
    for top in p.tops:
        for accel in p.accels_m_s2:
            for frame in (c for c in cfgs.values() if c["kind"] == "frames"):
                for speed in p.speeds_m_s:
                    per = {}
                    members = [(s, f"{s}/{top}") for s in EVENT_SOURCES] + [("frames", frame["name"])]
                    members += [
                        (h["kind"], h["name"]) for h in hybrids if h["top"] == top and h["label"] == frame["label"]
                    ]
                    for kind, cname in members:
                        lam = hybrid_gains[cname][0] if cname in hybrid_gains else gains[cname]
                        runs = [by_config[(cname, speed, accel, seed, lam)] for seed in p.seeds]
                        per[kind] = _source_cell(runs)
                    ok = {
                        k: v[v["verdict_key"]]["median"]
                        for k, v in per.items()
                        if v["responded_every_seed"] and k not in HYBRIDS
                    }
                    first = min(ok, key=ok.get) if ok else None
                    cells.append(
                        {
                            "top": top,
                            "accel_m_s2": accel,
                            "frames": frame["label"],
                            "speed_m_s": speed,
                            "sources": per,
                            "responds_first": first,
                            "holds": [k for k, v in per.items() if v["held"] == v["seeds"]],
                            "above_arm_bound": arm_bound is not None and speed > arm_bound,
                            **spans[(accel, speed)],
                        }
                    )
    sweep = {
        name: [{k: v for k, v in r.items() if k != "trace"} for r in rows] for name, rows in value["sweep"].items()
    }
    return {
        "params": {"seeds": list(p.seeds), "max_reversals": p.max_reversals, "stability_rule": p.stability_rule},
        "gains": gains,
        "hybrid_gains": hybrid_gains,
        "arm_bound_m_s": arm_bound,
        "picks": value.get("picks", {}),
        "no_stable_gain": list(value.get("no_stable_gain", [])),
        "sweep": sweep,
        "runs": list(records.values()),
        "cells": cells,
    }


def plot_map(res: dict, p: CrossoverParams, top: str, accel: float, path: Path) -> Path:
    """Which source responds first (colour) per frame pipeline (rows) and speed (columns); each cell
    annotated with the winner's median latency of its first command toward the target (``verdict_key``)
    and its lead over the runner-up (ms)."""
    frames = [label for label, _, _ in p.frame_configs]
    grid = np.full((len(frames), len(p.speeds_m_s)), WINNER_CODE[None])
    fig, ax = plt.subplots(figsize=(1.1 * len(p.speeds_m_s) + 4.5, 0.6 * len(frames) + 1.8))
    for c in res["cells"]:
        if c["top"] != top or c["accel_m_s2"] != accel:
            continue
        i, j = frames.index(c["frames"]), p.speeds_m_s.index(c["speed_m_s"])
        grid[i, j] = WINNER_CODE[c["responds_first"]]
        lat = sorted(
            v[v["verdict_key"]]["median"]
            for k, v in c["sources"].items()
            if v["responded_every_seed"] and k not in HYBRIDS  # a hybrid responds as its event source
        )
        text = "none" if not lat else f"{lat[0]:.0f}" + (f"\n+{lat[1] - lat[0]:.0f}" if len(lat) > 1 else "")
        held = "".join(HOLD_LETTERS[k] for k in c["holds"])
        ax.text(j, i, f"{text}\n{held or '-'}", ha="center", va="center", fontsize=7)
    ax.imshow(grid, cmap=plt.matplotlib.colors.ListedColormap(WINNER_COLOURS), vmin=0, vmax=3, aspect="auto")
    bound = res.get("arm_bound_m_s")
    above = [j for j, v in enumerate(p.speeds_m_s) if bound is not None and v > bound]
    for j in above:  # beyond what the arm can follow: hatched
        ax.add_patch(plt.Rectangle((j - 0.5, -0.5), 1, len(frames), fill=False, hatch="///", edgecolor="#555555", lw=0))
    ax.set_xticks(
        range(len(p.speeds_m_s)), [f"{v:g}" + ("*" if j in above else "") for j, v in enumerate(p.speeds_m_s)]
    )
    ax.set_yticks(range(len(frames)), frames)
    ax.set_xlabel(
        "robot speed (m/s)"
        + ("" if bound is None else f"; * hatched: above the arm's bound, {bound:.2f} m/s held over 20 ms")
    )
    handles = [plt.Rectangle((0, 0), 1, 1, color=col) for col in WINNER_COLOURS]
    ax.legend(
        handles,
        [SOURCE_LABELS["avf"], SOURCE_LABELS["tracker"], SOURCE_LABELS["frames"], "none in every seed"],
        loc="upper left",
        bbox_to_anchor=(1.01, 1.0),
        fontsize=7,
    )
    ax.set_title(
        f"first to respond (median first command toward the target, ms; lead) · {top} top · {accel:g} m/s²\n"
        "letters: held in every seed (A AVF, T tracker, F frames; a, t: the hybrids AVF/tracker → frames)",
        fontsize=8,
    )
    fig.tight_layout()
    return save_figure(fig, path)


def markdown(p: CrossoverParams, res: dict, figs: dict, command: str) -> str:
    picks = res.get("picks", {})
    rule = res["params"].get("stability_rule", "reversals")
    other = next((r for r in picks if r != rule), None)

    def _pick(r: str, name: str) -> list:
        v = picks.get(r, {}).get(name, {})
        return [cell(v.get("gain"), 0), cell(v.get("max_error_px"), 1), cell(v.get("rms_error_px"), 1)]

    rows = [
        [name, cell(g, 0), *_pick(rule, name)[1:], *(_pick(other, name) if other else [])]
        + [" ".join(f"{r['gain_per_s']:g}" for r in res["sweep"][name] if r["seed"] == 0)]
        for name, g in res["gains"].items()
    ]
    head = ["configuration", "λ (1/s)", "max px", "rms px"]
    if other:
        head += [f"λ by {other}", "max px", "rms px"]
    head.append("grid")
    md = [
        "## 5. When events win: the first to respond, per speed and frame pipeline",
        "",
        "Sudden starts over speed × acceleration × frame pipeline × robot top × source, "
        f"{len(p.seeds)} seeds each, every source at its own highest stable gain (a gain is stable when no seed "
        "loses the target and, under the rule `oscillation`, none's true image error oscillates outside the "
        "target's start and stop windows, or, under the old rule `reversals`, none's camera velocity turns round "
        f"more than {p.max_reversals} times; here `{rule}`; the highest stable gain whose next lower grid gain is "
        "stable too; max and RMS image error of its sweep runs beside it). Command: `" + command + "`.",
        "",
        "**Table 5.1 — gains per configuration** (λ, 1/s, from the sweep at "
        f"{p.sweep_speed_m_s:g} m/s, {p.sweep_accel_m_s2:g} m/s²)",
        "",
        md_table(head, rows),
        "",
    ]
    for name, (lam, lam_c) in res.get("hybrid_gains", {}).items():
        md += [f"- `{name}` runs its parts' gains: λ = {lam:g} /s in stage 2, {lam_c:g} /s in stage 3 (not swept)."]
    if res.get("hybrid_gains"):
        md.append("")
    if res["no_stable_gain"]:
        md += [
            "No grid gain was stable for " + ", ".join(res["no_stable_gain"]) + "; those run at the grid's lowest.",
            "",
        ]
    for i, ((top, accel), path) in enumerate(figs.items(), start=1):
        md += [
            f"![first to respond, {top} top, {accel:g} m/s²]({path})",
            "",
            f"*Figure 5.{i} — {top} top, {accel:g} m/s²: which source sends the arm its first command toward the "
            "target first, per "
            "frame pipeline and speed; A, T, F: the AVF, the event tracker, the frame camera held the target in every "
            f"seed.* Command: `{command}`.",
            "",
        ]
    table = []
    first_frames = res["cells"][0]["frames"] if res["cells"] else None
    for c in res["cells"]:
        for kind, v in c["sources"].items():
            if kind != "frames" and c["frames"] != first_frames:
                continue  # the event sources do not depend on the frame pipeline: their rows once
            lat = v["command_latency_ms"]
            table.append(
                [
                    c["top"],
                    cell(c["accel_m_s2"], 0),
                    c["frames"] if kind == "frames" or kind in HYBRIDS else "–",
                    cell(c["speed_m_s"], 1),
                    SOURCE_LABELS[kind],
                    f"{v['held']}/{v['seeds']}",
                    cell(lat["median"], 0),
                    f"{cell(lat['min'], 0)}–{cell(lat['max'], 0)}",
                    cell(v["response_latency_ms"]["median"], 0),
                    cell(v["first_toward_command_ms"]["median"], 0),
                    cell(v["toward_2mm_ms"]["median"], 0),
                    cell(v["backward_excursion_mm"]["median"], 1),
                    cell(v["max_error_px"]["median"], 1),
                ]
            )
    md += [
        "**Table 5.2 — every cell**: held (seeds), command latency (any direction; median, min–max over seeds, "
        "ms), the 2 mm response latency (any direction; median, ms), toward the target: the first command "
        "(≥ 1 cm/s along the target's motion), the first 2 mm (median, ms) and the backward excursion (median, "
        "mm), max error (median, DVS px); the event sources' rows once per top, "
        "acceleration and speed (they do not depend on the frame pipeline).",
        "",
        md_table(
            [
                "top",
                "a (m/s²)",
                "frames",
                "v (m/s)",
                "source",
                "held",
                "cmd lat",
                "spread",
                "2 mm lat",
                "toward cmd",
                "toward 2 mm",
                "back (mm)",
                "max err",
            ],
            table,
        ),
        "",
    ]
    bound = res.get("arm_bound_m_s")
    spans = {}
    for c in res["cells"]:
        spans.setdefault((c["accel_m_s2"], c["speed_m_s"]), c)
    md += [
        '**Table 5.3 — over what "held" holds**: per acceleration and speed, the target\'s travel within a run '
        "(m), the time of it at full speed (s), and whether the speed is above the arm's bound — the highest "
        "camera speed the arm held over 20 ms in any run of the map, whatever its sensor: "
        + ("none measured" if bound is None else f"**{bound:.2f} m/s**")
        + ". Above it no sensor can keep up; a start there is held only while the target stays in view.",
        "",
        md_table(
            ["a (m/s²)", "v (m/s)", "travel (m)", "at full speed (s)", "above the arm's bound"],
            [
                [
                    cell(a, 0),
                    cell(v, 1),
                    cell(c["travel_m"], 2),
                    cell(c["at_top_speed_s"], 2),
                    "yes" if c["above_arm_bound"] else "no",
                ]
                for (a, v), c in sorted(spans.items())
            ],
        ),
        "",
    ]
    return "\n".join(md)


def finish(p: CrossoverParams, value: dict, out_dir: Path, command: str) -> tuple[dict, str]:
    res = analyse(p, value, out_dir)
    figs = {}
    for top in p.tops:
        for accel in p.accels_m_s2:
            name = f"crossover_{top}_a{accel:g}.png"
            plot_map(res, p, top, accel, out_dir / name)
            figs[(top, accel)] = name
    return res, markdown(p, res, figs, command)
