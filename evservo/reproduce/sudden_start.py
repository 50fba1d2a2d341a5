"""Section 4: the sudden start over speeds × accelerations × modes, at the same gain and at each
mode's own highest stable gain, with and without the event feed-forward.

Every run is a run of the sweep engine (:func:`evservo.runs.spec.run_spec`: the resolved scenario's
fingerprint is its identity, its record and trace are kept in the report's result store, ``OUT/runs/``,
so a repeated report reuses it). The plan has three steps: (1) the λ sweep of ``classical`` and
``events`` at the sweep speed, (2) the sweep of ``auto`` (its classical stage at the classical mode's
best gain), (3) the grid. A mode's gain follows the rule of :mod:`evservo.runs.gains` named by
``stability_rule`` (stable = never lost and not oscillating, or, under the old rule, at most
``max_reversals`` reversals of the camera's velocity; the highest stable grid value whose lower
neighbour is stable too). Gain sets of the grid:

- ``same``: every mode and stage at the classical mode's highest stable λ;
- ``own``: each mode at its own highest stable λ (auto's classical stage at the classical one);
- ``own+ff``: as ``own`` with the AVF feed-forward (``LoopSettings.feedforward``; events and auto).

Each run keeps a compact trace (``traces/sudden_start/<key>.npz``, ``key`` its fingerprint: time,
error, lost, camera position, stage) from which its summary can be recomputed. The analysis and the report are in
:mod:`evservo.reproduce.sudden_start_report`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..loop.world_bounds import max_gain_per_s
from ..runs.gains import highest_stable
from ..runs.spec import RunSpec, run_spec
from .common import NEW_SUMMARY_KEYS, TRACE_KEYS, load_trace
from .params import SuddenStartParams, check_sweep_judgeable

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


def config_of(run: dict) -> tuple:
    """What tells the runs of the section apart: (mode, speed, acceleration, λ, λ_classical, feed-forward)."""
    return (
        run["mode"],
        run["speed_m_s"],
        run["accel_m_s2"],
        run["lambda_per_s"],
        run["lambda_classical_per_s"],
        run["feedforward"],
    )


def scenario(mode: str, speed_m_s: float, accel_m_s2: float, lam: float, lam_c: float, ff: bool, duration_s: float):
    """The resolved sudden start of one run."""
    from ..loop import sudden_start

    return sudden_start(speed_m_s, accel_m_s2).with_overrides(
        mode=mode, duration_s=duration_s, lambda_per_s=lam, lambda_classical_per_s=lam_c, feedforward=ff
    )


def _spec(p: SuddenStartParams, mode: str, speed: float, accel: float, lam: float, lam_c: float, ff: bool) -> RunSpec:
    sc = scenario(mode, speed, accel, lam, lam_c, ff, p.duration_s)
    params = dict(
        section="sudden_start",
        mode=mode,
        speed_m_s=speed,
        accel_m_s2=accel,
        lambda_per_s=lam,
        lambda_classical_per_s=lam_c,
        feedforward=ff,
        seed=sc.seed,
    )
    return run_spec(sc, params, speed, traces=True, trace_keys=TRACE_KEYS)


def run_of(spec: RunSpec, record: dict) -> dict:
    """One run of the section from its sweep-engine record: its summary's figures, the settings it ran
    with and a compact trace."""
    s, sc = record["summary"], spec.scenario
    out = {"key": spec.key, **{k: s[k] for k in SUMMARY_KEYS}}
    out.update({k: s[k] for k in NEW_SUMMARY_KEYS if k in s})
    out.update(
        mode=s["mode"],
        speed_m_s=spec.params["speed_m_s"],
        accel_m_s2=spec.params["accel_m_s2"],
        lambda_per_s=s["lambda_per_s"],
        lambda_classical_per_s=s["lambda_classical_per_s"],
        feedforward=s["feedforward"],
        duration_s=sc.duration_s,
        frame_rate_hz=s["frame_rate_hz"],
        frame_delay_ms=s["frame_delay_ms"],
        frame_exposure_ms=s["frame_exposure_ms"],
        arm_command_period_ms=s["arm_command_period_ms"],
        lost_hold_s=sc.settings.stages.lost_hold_s,
    )
    out["response_latency_ms"] = None if s["response_latency_s"] is None else 1000.0 * s["response_latency_s"]
    tr = load_trace(record)
    out["trace"] = {
        "time_s": tr["time_s"],
        "error_px": tr["error_px"],
        "lost": tr["lost"].astype(bool),
        "camera_xy_m": tr["camera_xyz_m"][:, :2],
        "stage": tr["stage"].astype(np.int8),
    }
    return out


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


def classical_gains(p: SuddenStartParams) -> list[float]:
    """The sweep's gains that the frame camera's rate admits (:func:`evservo.loop.world_bounds.max_gain_per_s`)."""
    sc = scenario("classical", p.sweep_speed_m_s, p.sweep_accel_m_s2, 1.0, 1.0, False, p.duration_s)
    rate_hz = sc.frame_camera.frame_rate_hz
    return [g for g in p.sweep_lambdas_per_s if g <= max_gain_per_s(rate_hz)]


def plan(p: SuddenStartParams):
    """The section's plan (:func:`evservo.runs.plans.run_plans`): sweep-engine runs; returns the raw runs."""
    v, a = p.sweep_speed_m_s, p.sweep_accel_m_s2
    probe = scenario("events", v, a, 1.0, 1.0, False, p.duration_s)
    check_sweep_judgeable(p.stability_rule, probe.duration_s, probe.target.motion_onset_s, "sudden_start duration_s")
    classical = [_spec(p, "classical", v, a, lam, lam, False) for lam in classical_gains(p)]
    events = [_spec(p, "events", v, a, lam, 20.0, False) for lam in p.sweep_lambdas_per_s]
    res = yield classical + events
    classical = [run_of(s, res[s.key]) for s in classical]
    events = [run_of(s, res[s.key]) for s in events]
    fallback = min(p.sweep_lambdas_per_s)
    rule = p.stability_rule
    lam_c = highest_stable(classical, "lambda_classical_per_s", p.max_reversals, rule) or fallback
    auto = [_spec(p, "auto", v, a, lam, lam_c, False) for lam in p.sweep_lambdas_per_s]
    res = yield auto
    auto = [run_of(s, res[s.key]) for s in auto]
    gains = {
        "classical": lam_c,
        "events": highest_stable(events, "lambda_per_s", p.max_reversals, rule) or fallback,
        "auto": highest_stable(auto, "lambda_per_s", p.max_reversals, rule) or fallback,
    }
    sweep = {"classical": classical, "events": events, "auto": auto}
    configs = gain_configs(gains)
    grid: dict[str, RunSpec] = {}
    for accel in p.accels_m_s2:
        for speed in p.speeds_m_s:
            for (_gset, mode), (lam, lc, ff) in configs.items():
                spec = _spec(p, mode, speed, accel, lam, lc, ff)
                grid[spec.key] = spec
    res = yield list(grid.values())
    return {"sweep": sweep, "gains": gains, "runs": {k: run_of(spec, res[k]) for k, spec in grid.items()}}
