"""Section "When events win": the sudden start over speed × acceleration × frame pipeline × robot top ×
feature source × seeds, each source at its own highest stable gain.

Sources: the paper's active visual features (``events`` mode, ``source = "avf"``), the event tracker
(``events`` mode, ``source = "tracker"``) and the frame camera (``classical`` mode) under each frame
pipeline of :attr:`CrossoverParams.frame_configs` (rate, delay from exposure midpoint to features); and
the hybrids (issue 18, item 6): mode ``auto`` — detect on events, servo on an event source, hand over
to the frame camera once the events fade — with the AVF as stage 2 (``hybrid-avf``: the paper's system)
and with the event tracker (``hybrid-tracker``), under the first frame pipeline of ``frame_configs``
(the model's own in the full report). A hybrid is not swept: it runs its parts' picked gains (the event
source's on its top for stage 2, that frame pipeline's for stage 3), so the map shows the parts put
together, not a third tuning.
The event sources do not depend on the frame pipeline; the frame camera segments both tops alike
(tests/loop/test_textured.py), so its runs are made on the two-tone top and stand for both.

Plan, in runs of the sweep engine (:func:`evservo.runs.spec.run_spec`: fingerprint identity, kept in
the report's result store ``OUT/runs/`` and reused by the next report): (1) each configuration's λ
sweep at ``sweep_speed_m_s`` over ``gains_per_s`` and the seeds, the gain picked by
:func:`evservo.runs.gains.pick` under ``stability_rule`` (the other rule's pick is kept beside it, with
the max and RMS image error of each); (2) the map's runs at those gains.
Each run keeps a compact trace (time, lost, error, camera position, commanded camera speed) from which
its figures are recomputed (tests/reproduce/test_reproduce.py). Analysis: :mod:`.crossover_report`.
"""

from __future__ import annotations

import numpy as np

from ..control.stages import EVENT_SOURCES
from ..loop.world_bounds import max_gain_per_s
from ..runs.gains import STABILITY_RULES, pick
from ..runs.spec import RunSpec, run_spec
from .common import NEW_SUMMARY_KEYS, TRACE_KEYS, load_trace
from .params import CrossoverParams, check_sweep_judgeable

TOP_SCENARIOS = {"two_tone": "sudden-start", "textured": "sudden-start-textured"}
SUMMARY_KEYS = (
    "lost",
    "lost_at_s",
    "max_error_px",
    "rms_error_px",
    "response_latency_s",
    "command_latency_s",
    "motion_onset_s",
    "camera_reversals",
    "peak_camera_speed_m_s",
    "stage_switch_times_s",
)


HYBRIDS = tuple(f"hybrid-{src}" for src in EVENT_SOURCES)
"""The hybrids' kinds: mode ``auto`` with each event source as stage 2 (module docstring)."""


def configs(p: CrossoverParams) -> list[dict]:
    """Every feature-source configuration: ``name``, ``kind``, ``mode``, ``source``, ``top``, frame
    ``rate_hz`` and ``delay_s`` (None for the event sources); a hybrid also names its ``parts`` (the
    configurations whose picked gains it runs: its event source's, its frame pipeline's)."""
    out = [
        {
            "name": f"{src}/{top}",
            "kind": src,
            "mode": "events",
            "source": src,
            "top": top,
            "rate_hz": None,
            "delay_s": None,
        }
        for src in EVENT_SOURCES
        for top in p.tops
    ]
    out += [
        {
            "name": f"frames/{label}",
            "kind": "frames",
            "mode": "classical",
            "source": "avf",
            "top": "two_tone",
            "rate_hz": rate,
            "delay_s": delay,
            "label": label,
        }
        for label, rate, delay in p.frame_configs
    ]
    label, rate, delay = p.frame_configs[0]
    out += [
        {
            "name": f"hybrid-{src}/{top}",
            "kind": f"hybrid-{src}",
            "mode": "auto",
            "source": src,
            "top": top,
            "rate_hz": rate,
            "delay_s": delay,
            "label": label,
            "parts": (f"{src}/{top}", f"frames/{label}"),
        }
        for src in EVENT_SOURCES
        for top in p.tops
    ]
    return out


def swept(cfgs: list[dict]) -> list[dict]:
    """The configurations with a λ sweep of their own: every one but the hybrids."""
    return [c for c in cfgs if "parts" not in c]


def config_of(run: dict) -> tuple:
    """What tells the runs of the section apart: (configuration name, speed, acceleration, seed, gain)."""
    return (run["config"], run["speed_m_s"], run["accel_m_s2"], run["seed"], run["gain_per_s"])


def scenario(
    cfg: dict,
    speed_m_s: float,
    accel_m_s2: float,
    seed: int,
    gain_per_s: float,
    duration_s: float,
    classical_gain_per_s: float | None = None,
):
    """The resolved sudden start of configuration ``cfg``, lasting ``duration_s`` past the onset.
    ``gain_per_s``: the stage 2 gain (the classical one in ``classical`` mode); ``classical_gain_per_s``:
    a hybrid's stage 3 gain (1/s)."""
    from ..loop import BUILTIN

    sc = BUILTIN[TOP_SCENARIOS[cfg["top"]]](speed_m_s, accel_m_s2)
    gain = {"lambda_classical_per_s": gain_per_s} if cfg["mode"] == "classical" else {"lambda_per_s": gain_per_s}
    if classical_gain_per_s is not None:
        gain["lambda_classical_per_s"] = classical_gain_per_s
    return sc.with_overrides(
        mode=cfg["mode"],
        source=cfg["source"],
        seed=seed,
        frame_rate_hz=cfg["rate_hz"],
        frame_delay_s=cfg["delay_s"],
        duration_s=sc.target.motion_onset_s + duration_s,
        **gain,
    )


def gains_within_bound(cfg: dict, p: CrossoverParams) -> list[float]:
    """The gains of ``p.gains_per_s`` that configuration ``cfg``'s update rate admits
    (:func:`evservo.loop.world_bounds.max_gain_per_s`): a frame camera at 30 fps runs to 60 /s, not 90."""
    sc = scenario(cfg, p.sweep_speed_m_s, p.sweep_accel_m_s2, p.seeds[0], min(p.gains_per_s), p.sweep_duration_s)
    rate_hz = sc.frame_camera.frame_rate_hz if cfg["mode"] == "classical" else sc.dvs_rate_hz
    return [g for g in p.gains_per_s if g <= max_gain_per_s(rate_hz)]


def _spec(
    cfg: dict, speed: float, accel: float, seed: int, lam: float, duration: float, lam_classical: float | None = None
) -> RunSpec:
    sc = scenario(cfg, speed, accel, seed, lam, duration, lam_classical)
    params = dict(section="crossover", config=cfg["name"], speed_m_s=speed, accel_m_s2=accel, gain_per_s=lam, seed=seed)
    if lam_classical is not None:
        params["gain_classical_per_s"] = lam_classical
    return run_spec(sc, params, speed, traces=True, trace_keys=TRACE_KEYS)


def run_of(spec: RunSpec, record: dict) -> dict:
    """One run of the section from its sweep-engine record: its figures and a compact trace."""
    s, q = record["summary"], spec.params
    out = {"key": spec.key, **{k: s[k] for k in SUMMARY_KEYS}}
    out.update({k: s[k] for k in NEW_SUMMARY_KEYS if k in s})
    out.update(
        config=q["config"],
        speed_m_s=q["speed_m_s"],
        accel_m_s2=q["accel_m_s2"],
        seed=q["seed"],
        gain_per_s=q["gain_per_s"],
        gain_classical_per_s=q.get("gain_classical_per_s"),
        frame_rate_hz=s["frame_rate_hz"],
        frame_delay_ms=s["frame_delay_ms"],
        dvs_rate_hz=s["dvs_rate_hz"],
    )
    tr = load_trace(record)
    out["trace"] = {
        "time_s": tr["time_s"],
        "lost": tr["lost"].astype(bool),
        "error_px": tr["error_px"],
        "camera_xy_m": tr["camera_xyz_m"][:, :2],
        "command_speed_m_s": tr["command_speed_m_s"],
        "stage": tr["stage"].astype(np.int8),
    }
    return out


def plan(p: CrossoverParams):
    """The section's plan (:func:`evservo.runs.plans.run_plans`): sweep-engine runs; returns the sweep,
    gains and runs."""
    cfgs = configs(p)
    probe = scenario(cfgs[0], p.sweep_speed_m_s, p.sweep_accel_m_s2, p.seeds[0], 1.0, p.sweep_duration_s)
    check_sweep_judgeable(p.stability_rule, probe.duration_s, probe.target.motion_onset_s, "crossover sweep_duration_s")
    sweep_specs = {
        c["name"]: [
            _spec(c, p.sweep_speed_m_s, p.sweep_accel_m_s2, seed, lam, p.sweep_duration_s)
            for lam in gains_within_bound(c, p)
            for seed in p.seeds
        ]
        for c in swept(cfgs)
    }
    res = yield [s for specs in sweep_specs.values() for s in specs]
    sweep = {name: [run_of(s, res[s.key]) for s in specs] for name, specs in sweep_specs.items()}
    picks = {
        rule: {name: pick(rows, "gain_per_s", p.max_reversals, rule) for name, rows in sweep.items()}
        for rule in STABILITY_RULES
    }
    picked = {name: v["gain"] for name, v in picks[p.stability_rule].items()}
    no_stable_gain = sorted(name for name, g in picked.items() if g is None)
    gains = {name: min(p.gains_per_s) if g is None else g for name, g in picked.items()}
    hybrid_gains = {c["name"]: [gains[part] for part in c["parts"]] for c in cfgs if "parts" in c}
    grid: dict[str, RunSpec] = {}
    for c in cfgs:
        lam, lam_c = hybrid_gains.get(c["name"], (gains.get(c["name"]), None))
        for accel in p.accels_m_s2:
            for speed in p.speeds_m_s:
                for seed in p.seeds:
                    spec = _spec(c, speed, accel, seed, lam, p.duration_s, lam_c)
                    grid[spec.key] = spec
    res = yield list(grid.values())
    runs = {k: run_of(spec, res[k]) for k, spec in grid.items()}
    return {
        "configs": cfgs,
        "sweep": sweep,
        "gains": gains,
        "hybrid_gains": hybrid_gains,
        "picks": picks,
        "no_stable_gain": no_stable_gain,
        "runs": runs,
    }
