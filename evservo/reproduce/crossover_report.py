"""Section "When events win": the map's analysis, tables and heatmaps from the crossover runs.

Per cell (robot top, acceleration, frame pipeline, speed) and source: how many seeds kept the target,
the response latency (time to the first command asking the camera for 1 cm/s: ``command_latency_s``;
and the onset → 2 mm of camera motion: ``response_latency_s``) as median and min–max over the seeds,
the max error; and toward the target (issue 18: ``first_toward_command_s``, the first command with 1 cm/s
along the target's true direction of motion; ``toward_2mm_s``; ``backward_excursion_mm``). *Responds
first*: the source with the lowest median latency of its first command toward the target
(``first_toward_command_ms``; ``command_latency_ms`` for runs stored before it) among those that
responded in every seed; *holds*: every seed kept the target.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from ..control.stages import EVENT_SOURCES
from .common import cell, md_table, save_figure, save_run_record
from .crossover import config_of, configs
from .params import CrossoverParams

TRACE_DIR = Path("traces") / "crossover"
SOURCE_LABELS = {"avf": "AVF (paper)", "tracker": "event tracker", "frames": "frame camera"}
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


def analyse(p: CrossoverParams, value: dict, out_dir: Path) -> dict:
    """Results of the section (JSON-ready): gains, sweep, every run and the map's cells."""
    records = {k: save_run_record(k, r, out_dir, TRACE_DIR) for k, r in value["runs"].items()}
    by_config = {config_of(r): r for r in records.values()}
    gains = value["gains"]
    cfgs = {c["name"]: c for c in configs(p)}
    cells = []
    for top in p.tops:
        for accel in p.accels_m_s2:
            for frame in (c for c in cfgs.values() if c["kind"] == "frames"):
                for speed in p.speeds_m_s:
                    per = {}
                    for kind, cname in [(s, f"{s}/{top}") for s in EVENT_SOURCES] + [("frames", frame["name"])]:
                        lam = gains[cname]
                        runs = [by_config[(cname, speed, accel, seed, lam)] for seed in p.seeds]
                        per[kind] = _source_cell(runs)
                    ok = {k: v[v["verdict_key"]]["median"] for k, v in per.items() if v["responded_every_seed"]}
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
                        }
                    )
    sweep = {
        name: [{k: v for k, v in r.items() if k != "trace"} for r in rows] for name, rows in value["sweep"].items()
    }
    return {
        "params": {"seeds": list(p.seeds), "max_reversals": p.max_reversals, "stability_rule": p.stability_rule},
        "gains": gains,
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
        lat = sorted(v[v["verdict_key"]]["median"] for v in c["sources"].values() if v["responded_every_seed"])
        text = "none" if not lat else f"{lat[0]:.0f}" + (f"\n+{lat[1] - lat[0]:.0f}" if len(lat) > 1 else "")
        held = "".join(k[0].upper() for k in c["holds"])
        ax.text(j, i, f"{text}\n{held or '-'}", ha="center", va="center", fontsize=7)
    ax.imshow(grid, cmap=plt.matplotlib.colors.ListedColormap(WINNER_COLOURS), vmin=0, vmax=3, aspect="auto")
    ax.set_xticks(range(len(p.speeds_m_s)), [f"{v:g}" for v in p.speeds_m_s])
    ax.set_yticks(range(len(frames)), frames)
    ax.set_xlabel("robot speed (m/s)")
    handles = [plt.Rectangle((0, 0), 1, 1, color=col) for col in WINNER_COLOURS]
    ax.legend(
        handles,
        [SOURCE_LABELS["avf"], SOURCE_LABELS["tracker"], SOURCE_LABELS["frames"], "none in every seed"],
        loc="upper left",
        bbox_to_anchor=(1.01, 1.0),
        fontsize=7,
    )
    ax.set_title(
        f"first to respond (median first command toward the target, ms; lead) · {top} top · {accel:g} m/s² · "
        "letters: sources that held in every seed",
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
                    c["frames"] if kind == "frames" else "–",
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
