"""Section 4: the sudden start over speeds × accelerations × modes, at the same gain and at each
mode's own highest stable gain, with and without the event feed-forward.

The plan runs in three steps on the pool: (1) the λ sweep of ``classical`` and ``events`` at the
sweep speed, (2) the sweep of ``auto`` (its classical stage at the classical mode's best gain),
(3) the grid. Stable = never lost and at most ``max_reversals`` reversals of the camera's
velocity (as ``scripts/sweep_lambda.py``); a mode's gain is the highest stable grid value whose
lower neighbour is stable too (:func:`highest_stable`). Gain sets of the grid:

- ``same``: every mode and stage at the classical mode's highest stable λ;
- ``own``: each mode at its own highest stable λ (auto's classical stage at the classical one);
- ``own+ff``: as ``own`` with the AVF feed-forward (``LoopSettings.feedforward``; events and auto).

Each run keeps a compact trace (``traces/sudden_start/<key>.npz``: time, error, lost, camera
position, stage) from which its summary can be recomputed. The analysis and the report are in
:mod:`evservo.reproduce.sudden_start_report`.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from .params import SuddenStartParams
from .scheduler import Job

GAIN_SETS = ("same", "own", "own+ff")
SERIES = (
    ("own", "auto"),
    ("own", "events"),
    ("own", "classical"),
    ("own+ff", "auto"),
    ("own+ff", "events"),
    ("same", "auto"),
    ("same", "events"),
    ("same", "classical"),
)
"""(gain set, mode) pairs shown in the tables, in order."""
TRACE_DIR = Path("traces") / "sudden_start"
SUMMARY_KEYS = (
    "lost",
    "lost_at_s",
    "max_error_px",
    "rms_error_px",
    "response_latency_s",
    "motion_onset_s",
    "stage_switch_times_s",
    "camera_reversals",
    "peak_camera_speed_m_s",
    "dvs_rate_hz",
    "dvs_samples",
    "wall_time_s",
    "rtf",
    "steps",
)


def run_key(mode: str, speed: float, accel: float, lam: float, lam_c: float, ff: bool) -> str:
    """A file-name-safe key naming one run's configuration (identical runs share it)."""
    return f"{mode}_v{speed:.2f}_a{accel:g}_l{lam:g}_lc{lam_c:g}_ff{int(ff)}"


def run_one(
    mode: str,
    speed_m_s: float,
    accel_m_s2: float,
    lambda_per_s: float,
    lambda_classical_per_s: float,
    feedforward: bool,
    duration_s: float,
) -> dict:
    """One headless sudden start; its summary's figures, the settings it ran with and a compact trace."""
    from ..loop import sudden_start
    from ..runs.run import run_scenario

    sc = sudden_start(speed_m_s, accel_m_s2).with_overrides(
        mode=mode, duration_s=duration_s, lambda_per_s=lambda_per_s, lambda_classical_per_s=lambda_classical_per_s
    )
    settings = replace(sc.settings, feedforward=feedforward)
    res = run_scenario(sc, settings, speed_m_s=speed_m_s)
    s, tr = res.summary, res.trace.arrays
    out = {k: s[k] for k in SUMMARY_KEYS}
    out.update(
        mode=mode,
        speed_m_s=speed_m_s,
        accel_m_s2=accel_m_s2,
        lambda_per_s=lambda_per_s,
        lambda_classical_per_s=lambda_classical_per_s,
        feedforward=feedforward,
        duration_s=duration_s,
        frame_rate_hz=sc.frame_camera.frame_rate_hz,
        frame_delay_ms=1e3 * sc.frame_camera.delay_s,
        frame_exposure_ms=1e3 * sc.frame_camera.exposure_s,
        arm_command_period_ms=1e3 * sc.arm_drive.command_period_s,
        lost_hold_s=settings.stages.lost_hold_s,
    )
    out["response_latency_ms"] = None if s["response_latency_s"] is None else 1000.0 * s["response_latency_s"]
    out["trace"] = {
        "time_s": tr["time_s"],
        "error_px": tr["error_px"],
        "lost": tr["lost"].astype(bool),
        "camera_xy_m": tr["camera_xyz_m"][:, :2],
        "stage": tr["stage"].astype(np.int8),
    }
    return out


def _job(p: SuddenStartParams, mode: str, speed: float, accel: float, lam: float, lam_c: float, ff: bool) -> Job:
    return Job(
        run_key(mode, speed, accel, lam, lam_c, ff),
        "evservo.reproduce.sudden_start:run_one",
        dict(
            mode=mode,
            speed_m_s=speed,
            accel_m_s2=accel,
            lambda_per_s=lam,
            lambda_classical_per_s=lam_c,
            feedforward=ff,
            duration_s=p.duration_s,
        ),
    )


def stable(run: dict, max_reversals: int) -> bool:
    return (not run["lost"]) and run["camera_reversals"] <= max_reversals


def highest_stable(rows: list[dict], gain_key: str, max_reversals: int) -> float | None:
    """The highest gain of ``rows`` that is stable and whose next lower grid gain is stable too (the
    lowest needs only itself); None when there is none.

    Not "below the first unstable one" (``scripts/sweep_lambda.py``): the reversal count of one run
    is noisy near the stick-slip of the AVF servo (no features → zero command), and a single
    unstable low gain under a stable range above it was seen (events: unstable at 8 /s, stable
    from 12 to 90 /s); two stable neighbours in a row keep one lucky run from being chosen.
    """
    ordered = sorted(rows, key=lambda r: r[gain_key])
    ok = [stable(r, max_reversals) for r in ordered]
    best = None
    for i, r in enumerate(ordered):
        if ok[i] and (i == 0 or ok[i - 1]):
            best = r[gain_key]
    return best


def gain_configs(gains: dict) -> dict:
    """``(gain set, mode) → (λ, λ_classical, feed-forward)`` from the sweep's gains."""
    lc, le, la = gains["classical"], gains["events"], gains["auto"]
    return {
        ("same", "auto"): (lc, lc, False),
        ("same", "events"): (lc, lc, False),
        ("same", "classical"): (lc, lc, False),
        ("own", "auto"): (la, lc, False),
        ("own", "events"): (le, lc, False),
        ("own", "classical"): (lc, lc, False),
        ("own+ff", "auto"): (la, lc, True),
        ("own+ff", "events"): (le, lc, True),
    }


def plan(p: SuddenStartParams):
    """The section's plan (see :mod:`evservo.reproduce.scheduler`); returns the raw runs."""
    v, a = p.sweep_speed_m_s, p.sweep_accel_m_s2
    first = [_job(p, "classical", v, a, lam, lam, False) for lam in p.sweep_lambdas_per_s]
    first += [_job(p, "events", v, a, lam, 20.0, False) for lam in p.sweep_lambdas_per_s]
    res = yield first
    classical = [res[j.key] for j in first[: len(p.sweep_lambdas_per_s)]]
    events = [res[j.key] for j in first[len(p.sweep_lambdas_per_s) :]]
    fallback = min(p.sweep_lambdas_per_s)
    lam_c = highest_stable(classical, "lambda_classical_per_s", p.max_reversals) or fallback
    auto_jobs = [_job(p, "auto", v, a, lam, lam_c, False) for lam in p.sweep_lambdas_per_s]
    res = yield auto_jobs
    auto = [res[j.key] for j in auto_jobs]
    gains = {
        "classical": lam_c,
        "events": highest_stable(events, "lambda_per_s", p.max_reversals) or fallback,
        "auto": highest_stable(auto, "lambda_per_s", p.max_reversals) or fallback,
    }
    sweep = {"classical": classical, "events": events, "auto": auto}
    configs = gain_configs(gains)
    grid: dict[str, Job] = {}
    for accel in p.accels_m_s2:
        for speed in p.speeds_m_s:
            for (_gset, mode), (lam, lc, ff) in configs.items():
                job = _job(p, mode, speed, accel, lam, lc, ff)
                grid[job.key] = job
    res = yield list(grid.values())
    return {"sweep": sweep, "gains": gains, "runs": res}
