"""``index.md`` and ``results.json``: the sections in order, the targets, where we differ from the paper.

The sections' markdown comes from their modules; this module adds the header (command, machine,
time), the table of targets (measured value, what is required, met or not, and why) and a short
list of the disagreements with the paper, every figure in them read from the results.
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
from pathlib import Path

from ..io.atomic import atomic_write
from .common import cell, jsonable, md_table

ROOT = Path(__file__).resolve().parents[2]


def git_commit() -> str:
    try:
        sha = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True, timeout=10
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=10,
        ).stdout.strip()
        return f"{sha}{' (with uncommitted changes)' if dirty else ''}" if sha else "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def machine() -> dict:
    return {
        "cpus": os.cpu_count(),
        "python": platform.python_version(),
        "platform": platform.platform(),
        "load_average_1min": os.getloadavg()[0],
    }


def _pick(ratios: list, gset: str, accel: float, key: str):
    return next((r[key] for r in ratios if r["gain_set"] == gset and r["accel_m_s2"] == accel), None)


def targets(results: dict) -> list[dict]:
    """Each target: what was measured, what is required, whether it is met, and why (from the results)."""
    out = []
    bench = results.get("benchmarks")
    if bench:
        h = bench["headline"]
        out.append(
            {
                "target": "whole pipeline ≥ 20 Meps (synthetic 2 Meps stream, per CPU second)",
                "measured": h["pipeline_meps_cpu"],
                "required": 20.0,
                "met": h["pipeline_meps_cpu"] >= 20.0,
                "why": "numba kernels per packet; figure per CPU second, the machine is shared",
            }
        )
        for stream, ratio in h["filter_over_dv"].items():
            out.append(
                {
                    "target": f"our noise filter ≥ dv-processing's, {stream} stream "
                    "(CPU-time ratio dv-processing / ours)",
                    "measured": ratio,
                    "required": 1.0,
                    "met": ratio >= 1.0,
                    "why": "a numba kernel on the structured array; dv-processing's filter is compiled C++ on its "
                    "own EventStore (built before timing)"
                    if ratio >= 1.0
                    else f"on this sparse stream ({h['events_per_packet'][stream]:.0f} events per packet on average) "
                    "the per-packet call from Python costs more than the filtering; dv-processing's C++ call "
                    "is cheaper",
                }
            )
        for mode, rtf in h["rtf_headless"].items():
            out.append(
                {
                    "target": f"real-time factor ≥ 1.0, headless, {mode} mode (sudden start)",
                    "measured": rtf,
                    "required": 1.0,
                    "met": rtf >= 1.0,
                    "why": "a 1 ms control step costs about as much wall time as it simulates, spread over rendering, "
                    "physics, the sensor, the pipeline and control (table 7.3); the machine is shared"
                    + ("; the classical source adds the frame camera's render at 30 Hz" if mode != "events" else ""),
                }
            )
        if h["rtf_app"] is not None:
            out.append(
                {
                    "target": "real-time factor ≥ 1.0 with the app's snapshot publishing on (auto mode)",
                    "measured": h["rtf_app"],
                    "required": 1.0,
                    "met": h["rtf_app"] >= 1.0,
                    "why": "the GUI thread's payload shares the interpreter with the sim thread (table 7.4)",
                }
            )
    ss = results.get("sudden_start")
    if ss:
        accel = max(ss["params"]["accels_m_s2"])
        lat = _pick(ss["ratios"], "own", accel, "median_latency_ratio_classical_over_auto")
        env = _pick(ss["ratios"], "own", accel, "envelope_ratio_auto_over_classical")
        lim = ss["limits"]
        out.append(
            {
                "target": f"event response latency ≥ 10× shorter than classical (median classical / auto, own gains, "
                f"{accel:g} m/s²)",
                "measured": lat,
                "required": 10.0,
                "met": lat is not None and lat >= 10.0,
                "why": "the event stage cannot respond before the robot has moved one uniform half of its two-tone "
                "top: a pixel's first transition needs the second edge (Δt = L / v; table 4.5), while the "
                f"frame camera's features arrive {lim['frame_delay_ms']:.1f} ms after each exposure midpoint "
                f"({lim['frame_rate_hz']:g} fps)",
            }
        )
        out.append(
            {
                "target": f"fastest sudden start tracked by auto ≥ 2× classical's (own gains, {accel:g} m/s²)",
                "measured": env,
                "required": 2.0,
                "met": env is not None and env >= 2.0,
                "why": "both servos drive the same arm within the same joint speed limits (peak camera speeds in "
                "table 4.3), so a robot faster than the arm can follow drifts out of view whatever the feature "
                "source; what loss remains depends on how much image room each camera leaves on the robot's side",
            }
        )
    return out


def disagreements(results: dict) -> list[str]:
    """Where our system does not behave as the paper says, in words, with the measured figures."""
    out = []
    ss = results.get("sudden_start")
    if ss:
        accel = max(ss["params"]["accels_m_s2"])
        lat = _pick(ss["ratios"], "own", accel, "median_latency_ratio_classical_over_auto")
        env = _pick(ss["ratios"], "own", accel, "envelope_ratio_auto_over_classical")
        if lat is not None and lat < 1.0:
            out.append(
                f"The paper says events reduce the response time; here the event stage responds later than the "
                f"frame camera (median classical / auto latency {lat:.2f} at {accel:g} m/s², table 4.5): the first "
                "transition needs the robot to have moved one uniform half of its top."
            )
        if env is not None and env < 2.0:
            out.append(
                f"The paper says the AVF stage keeps a suddenly starting target that classical IBVS loses; here "
                f"the fastest start auto tracks is {env:.2f}× classical's (table 4.3). Both servos drive the same "
                "arm within the same joint speed limits, so a robot faster than the arm can follow drifts out of "
                "view whatever the feature source."
            )
    f8 = results.get("fig8")
    if f8 and f8["phases"]:
        c = f8["phases"][-1]
        if not c["flat"]:
            out.append(
                f"The paper's histogram becomes homogeneous when the arm catches up (its fig. 8c); ours is not "
                f"flat then (peak·bins/n = {c['flatness_measure']:.1f}, table 2.1): the AVF is lost because too few "
                "transitions fall in the band, the second rule of the stage machine."
            )
    f10 = results.get("fig10")
    if f10 and f10.get("centre_error_mean_px") is not None:
        out.append(
            f"With the arm still the AVF's centre sits {f10['centre_error_mean_px']:.1f} px behind the robot's true "
            "centre on average (table 3.1): only the rear half of the top has made transitions (the front edge's "
            "pixels have seen one edge only), a bias the paper does not discuss."
        )
    return out


def index_markdown(meta: dict, sections: list[str], results: dict) -> str:
    tg = results.get("targets", [])
    lines = [
        "# evservo — reproduction of the paper's experiments and the benchmarks",
        "",
        f"Made by `{meta['command']}` in {meta['wall_time_s']:.0f} s on {meta['machine']['cpus']} CPUs "
        f"(load average {meta['machine']['load_average_1min']:.2f} at the start), commit {meta['commit']}, "
        f"{meta['started']}. "
        + (
            "Quick mode: short runs and few speeds, for the tests; the figures are not the full report. "
            if meta["quick"]
            else ""
        )
        + "Every number in the tables is in `results.json`; traces behind them are in `traces/`.",
        "",
    ]
    lines += sections
    lines += ["## Targets", "", "**Table T — the targets of the issue** (measured in this run).", ""]
    lines.append(
        md_table(
            ["target", "measured", "required", "met", "why"],
            [[t["target"], cell(t["measured"], 2), cell(t["required"], 1), cell(t["met"]), t["why"]] for t in tg],
        )
    )
    lines += ["", "## Where our system disagrees with the paper", ""]
    lines += [f"- {d}" for d in results.get("disagreements", [])] or ["- (no section that judges it was run)"]
    lines.append("")
    return "\n".join(lines)


def write(out_dir: Path, meta: dict, sections: list[str], results: dict) -> tuple[Path, Path]:
    """Add the targets and disagreements to ``results``; write ``results.json`` and ``index.md`` atomically."""
    results["targets"] = targets(results)
    results["disagreements"] = disagreements(results)
    results["meta"] = meta
    data = jsonable(results)
    rj, idx = out_dir / "results.json", out_dir / "index.md"
    with atomic_write(rj) as tmp:
        tmp.write_text(json.dumps(data, indent=1, ensure_ascii=False) + "\n")
    with atomic_write(idx) as tmp:
        tmp.write_text(index_markdown(meta, sections, data), encoding="utf-8")
    return idx, rj
