"""Section 4's analysis: envelopes, latency ratios, tables and figures from the sudden-start runs.

The *envelope* of a series (gain set, mode, acceleration) is the fastest grid speed up to which
every run kept the target (the highest v with no loss at any grid speed <= v); None when the
slowest run already lost it. Latency ratios are classical / auto (and classical / events) per
speed, summarised by their median.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..runs.gains import stable
from .common import DASH, cell, cells, md_table, save_run_record
from .figs45 import TOP_HALF_M
from .params import SuddenStartParams
from .sudden_start import SERIES, TRACE_DIR, config_of, gain_configs
from .sudden_start_plots import example_speed, plot_envelope, plot_error_latency, plot_example


def envelope(runs_by_speed: list[dict]) -> tuple[float | None, float | None]:
    """(fastest speed tracked with no loss at or below it, first lost speed) of one series."""
    best, first_lost = None, None
    for r in sorted(runs_by_speed, key=lambda r: r["speed_m_s"]):
        if r["lost"]:
            first_lost = r["speed_m_s"]
            break
        best = r["speed_m_s"]
    return best, first_lost


def _series_runs(by_config: dict, configs: dict, p: SuddenStartParams, gset: str, mode: str, accel: float) -> list:
    lam, lc, ff = configs[(gset, mode)]
    return [by_config[(mode, v, accel, lam, lc, ff)] for v in p.speeds_m_s]


def analyse(p: SuddenStartParams, value: dict, out_dir: Path) -> dict:
    """Results of the section (JSON-ready): gains, sweep, every run, envelopes and ratios."""
    gains = value["gains"]
    configs = gain_configs(gains)
    records = {k: save_run_record(k, r, out_dir, TRACE_DIR) for k, r in value["runs"].items()}
    by_config = {config_of(r): r for r in records.values()}

    def sweep_record(r):
        key = r["key"]  # the run's fingerprint; a sweep run that is also a grid run shares its trace
        return save_run_record(key, r, out_dir, TRACE_DIR) | {"stable": stable(r, p.max_reversals, p.stability_rule)}

    sweep = {m: [sweep_record(r) for r in rows] for m, rows in value["sweep"].items()}
    top = max(p.sweep_lambdas_per_s)
    envelopes, ratios = [], []
    for accel in p.accels_m_s2:
        for gset, mode in SERIES:
            best, lost = envelope(_series_runs(by_config, configs, p, gset, mode, accel))
            lam, lc, ff = configs[(gset, mode)]
            envelopes.append(
                {
                    "gain_set": gset,
                    "mode": mode,
                    "accel_m_s2": accel,
                    "lambda_per_s": lam,
                    "lambda_classical_per_s": lc,
                    "feedforward": ff,
                    "fastest_tracked_m_s": best,
                    "first_lost_m_s": lost,
                }
            )
        for gset in ("own", "same"):
            env = {
                e["mode"]: e["fastest_tracked_m_s"]
                for e in envelopes
                if e["gain_set"] == gset and e["accel_m_s2"] == accel
            }
            per_speed = []
            for v in p.speeds_m_s:
                lat = {
                    m: by_config[(m, v, accel, *configs[(gset, m)])]["response_latency_ms"]
                    for m in ("auto", "events", "classical")
                }
                per_speed.append(
                    {
                        "speed_m_s": v,
                        **{f"latency_ms_{m}": lat[m] for m in lat},
                        "half_top_ms": time_to_cover_ms(TOP_HALF_M, v, accel),
                        "classical_over_auto": _ratio(lat["classical"], lat["auto"]),
                        "classical_over_events": _ratio(lat["classical"], lat["events"]),
                    }
                )
            ratios.append(
                {
                    "gain_set": gset,
                    "accel_m_s2": accel,
                    "per_speed": per_speed,
                    "median_latency_ratio_classical_over_auto": _median([r["classical_over_auto"] for r in per_speed]),
                    "median_latency_ratio_classical_over_events": _median(
                        [r["classical_over_events"] for r in per_speed]
                    ),
                    "envelope_ratio_auto_over_classical": _ratio(env.get("auto"), env.get("classical")),
                    "envelope_ratio_events_over_classical": _ratio(env.get("events"), env.get("classical")),
                }
            )
    return {
        "params": {"speeds_m_s": list(p.speeds_m_s), "accels_m_s2": list(p.accels_m_s2), "duration_s": p.duration_s},
        "gains": gains,
        "gain_at_top_of_grid": {m: g >= top for m, g in gains.items()},
        "no_stable_gain": [m for m, rows in sweep.items() if not any(r["stable"] for r in rows)],
        "sweep_grid_per_s": list(p.sweep_lambdas_per_s),
        "sweep_speed_m_s": p.sweep_speed_m_s,
        "sweep_accel_m_s2": p.sweep_accel_m_s2,
        "max_reversals": p.max_reversals,
        "stability_rule": p.stability_rule,
        "sweep": sweep,
        "runs": list(records.values()),
        "envelopes": envelopes,
        "ratios": ratios,
        "limits": _limits(records),
    }


def _limits(records: dict) -> dict:
    r = next(iter(records.values()))
    return {
        k: r[k]
        for k in (
            "frame_rate_hz",
            "frame_delay_ms",
            "frame_exposure_ms",
            "arm_command_period_ms",
            "dvs_rate_hz",
            "lost_hold_s",
        )
    }


def time_to_cover_ms(distance_m: float, speed_m_s: float, accel_m_s2: float) -> float:
    """Time (ms) from the onset until the robot has covered ``distance_m`` (ramp at ``accel_m_s2``, then cruise)."""
    ramp_m = speed_m_s**2 / (2 * accel_m_s2)
    if distance_m <= ramp_m:
        return 1e3 * float(np.sqrt(2 * distance_m / accel_m_s2))
    return 1e3 * (speed_m_s / accel_m_s2 + (distance_m - ramp_m) / speed_m_s)


def _ratio(a, b):
    return None if a is None or b is None or b == 0 else float(a) / float(b)


def _median(values):
    v = [x for x in values if x is not None]
    return float(np.median(v)) if v else None


# ------------------------------------------------------------------------------------ markdown
def _detail_rows(res: dict, gset_list, accel: float) -> list[list[str]]:
    configs = gain_configs(res["gains"])
    by_config = {config_of(r): r for r in res["runs"]}
    rows = []
    for v in res["params"]["speeds_m_s"]:
        for gset, mode in SERIES:
            if gset not in gset_list:
                continue
            r = by_config[(mode, v, accel, *configs[(gset, mode)])]
            rows.append(
                [
                    cell(v, 2),
                    f"{mode}{' + ff' if r['feedforward'] else ''}",
                    cell(r["lost"]),
                    cell(r["max_error_px"]),
                    cell(r["rms_error_px"]),
                    cell(r["response_latency_ms"], 0),
                    cells(r["stage_switch_times_s"]),
                    cell(r["camera_reversals"], 0),
                ]
            )
    return rows


SWEEP_GAIN_KEY = {"classical": "lambda_classical_per_s", "events": "lambda_per_s", "auto": "lambda_per_s"}
"""The summary key that holds the gain a mode's sweep varies."""


def sweep_rows(res: dict) -> list[list[str]]:
    """Table 4.1's rows: one per grid gain λ (1/s), each mode's sweep run *at that λ* (reversals,
    oscillation px, stable, lost, max px), or dashes where the mode did not run it (the frame camera
    runs only the gains its frame rate admits: :func:`evservo.reproduce.sudden_start.classical_gains`)."""
    by_gain = {m: {float(r[SWEEP_GAIN_KEY[m]]): r for r in res["sweep"][m]} for m in SWEEP_GAIN_KEY}
    rows = []
    for lam in res["sweep_grid_per_s"]:
        row = [cell(lam, 0)]
        for m in SWEEP_GAIN_KEY:
            r = by_gain[m].get(float(lam))
            if r is None:
                row += [DASH] * 5
                continue
            row += [
                cell(r["camera_reversals"], 0),
                cell(r.get("oscillation_px"), 2),
                cell(r["stable"]),
                cell(r["lost"]),
                cell(r["max_error_px"]),
            ]
        rows.append(row)
    return rows


def markdown(res: dict, figs: dict, command: str) -> str:
    g, lim = res["gains"], res["limits"]
    out = ["## 4. The sudden start: auto, events and classical", ""]
    out.append(
        f"Scenario `sudden-start`: the robot rests at the DVS image centre for 0.5 s, accelerates to the "
        f"speed under test, cruises 0.45 m to the image's right and stops; each run lasts "
        f"{res['params']['duration_s']:g} simulated s. Lost = the robot's true centre left the active camera's "
        "image at some step (ground truth). Response latency = motion onset → the camera has moved 2 mm. "
        f"Command: `{command}`."
    )
    out += ["", "**Table 4.1 — gains, rates and limits in force** (gains from the sweep of table 4.2).", ""]
    out.append(
        md_table(
            [
                "mode",
                "gain set",
                "λ AVF stage (1/s)",
                "λ classical stage (1/s)",
                "control rate (Hz)",
                "frame rate (Hz)",
                "frame delay (ms)",
                "exposure (ms)",
                "arm command cycle (ms)",
            ],
            [
                [
                    m,
                    gs,
                    cell(lam, 0),
                    cell(lc, 0),
                    cell(lim["dvs_rate_hz"] if m != "classical" else lim["frame_rate_hz"], 0),
                    cell(lim["frame_rate_hz"], 0),
                    cell(lim["frame_delay_ms"], 1),
                    cell(lim["frame_exposure_ms"], 1),
                    cell(lim["arm_command_period_ms"], 1),
                ]
                for (gs, m), (lam, lc, ff) in gain_configs(g).items()
                if gs != "own+ff"
            ],
        )
    )
    out += [
        "",
        f"**Table 4.2 — λ sweep** at {res['sweep_speed_m_s']:g} m/s, {res['sweep_accel_m_s2']:g} m/s²: "
        "reversals of the camera velocity (a figure) and stability under the rule "
        f"`{res.get('stability_rule', 'reversals')}` "
        f"(oscillation: not lost and the true image error does not oscillate outside the start and stop windows; "
        f"reversals: not lost and at most {res['max_reversals']} reversals; a mode's "
        "gain is its highest stable λ whose lower neighbour on the grid is stable too). "
        f"Highest stable: classical {g['classical']:g}, events {g['events']:g}, auto {g['auto']:g} /s"
        + ("; a gain at the top of the grid is only a lower bound" if any(res["gain_at_top_of_grid"].values()) else "")
        + (
            f"; no stable gain for {', '.join(res['no_stable_gain'])}: the lowest grid value is used"
            if res["no_stable_gain"]
            else ""
        )
        + ".",
        "",
    ]
    rows = sweep_rows(res)
    out.append(
        md_table(
            ["λ (1/s)"]
            + [
                f"{m} {c}"
                for m in ("classical", "events", "auto")
                for c in ("reversals", "osc px", "stable", "lost", "max px")
            ],
            rows,
        )
    )
    out += [
        "",
        "**Table 4.3 — envelope: the fastest sudden start tracked without loss** (grid speed with no loss at "
        "or below it; first lost speed beside it).",
        "",
    ]
    accels = res["params"]["accels_m_s2"]
    rows = []
    for gset, mode in SERIES:
        env = {e["accel_m_s2"]: e for e in res["envelopes"] if e["gain_set"] == gset and e["mode"] == mode}
        e0 = env[accels[0]]
        rows.append(
            [mode, gset, cell(e0["lambda_per_s"], 0), cell(e0["feedforward"])]
            + sum(([cell(env[a]["fastest_tracked_m_s"], 2), cell(env[a]["first_lost_m_s"], 2)] for a in accels), [])
        )
    out.append(
        md_table(
            ["mode", "gain set", "λ (1/s)", "feed-forward"]
            + sum(([f"fastest tracked (m/s) at {a:g} m/s²", f"first lost (m/s) at {a:g} m/s²"] for a in accels), []),
            rows,
        )
    )
    out += [
        "",
        f"![envelope]({figs['envelope']})",
        "",
        "*Figure 4.1 — the envelope per mode and gain set (plain bars: own gains; dotted: own gains with the "
        "feed-forward; hatched: all at the same gain), one panel per acceleration; × marks the first speed "
        f"lost.* Command: `{command}`.",
        "",
    ]
    out += [
        "**Table 4.4 — latency and envelope ratios** (median over the speeds of classical latency / event "
        "latency; fastest tracked auto / classical).",
        "",
    ]
    out.append(
        md_table(
            [
                "gain set",
                "acceleration (m/s²)",
                "median latency classical / auto",
                "median latency classical / events",
                "envelope auto / classical",
                "envelope events / classical",
            ],
            [
                [
                    r["gain_set"],
                    cell(r["accel_m_s2"], 1),
                    cell(r["median_latency_ratio_classical_over_auto"], 2),
                    cell(r["median_latency_ratio_classical_over_events"], 2),
                    cell(r["envelope_ratio_auto_over_classical"], 2),
                    cell(r["envelope_ratio_events_over_classical"], 2),
                ]
                for r in res["ratios"]
            ],
        )
    )
    out += [
        "",
        "**Table 4.5 — response latency per speed, own gains** (half-top = the time the robot needs to move "
        f"one uniform half of its top, {TOP_HALF_M:g} m: no pixel can make a transition before that).",
        "",
    ]
    rows = []
    for r in res["ratios"]:
        if r["gain_set"] != "own":
            continue
        for q in r["per_speed"]:
            rows.append(
                [
                    cell(r["accel_m_s2"], 1),
                    cell(q["speed_m_s"], 2),
                    cell(q["half_top_ms"], 0),
                    cell(q["latency_ms_auto"], 0),
                    cell(q["latency_ms_events"], 0),
                    cell(q["latency_ms_classical"], 0),
                    cell(q["classical_over_auto"], 2),
                ]
            )
    out.append(
        md_table(
            [
                "acceleration (m/s²)",
                "speed (m/s)",
                "half-top time (ms)",
                "auto (ms)",
                "events (ms)",
                "classical (ms)",
                "classical / auto",
            ],
            rows,
        )
    )
    out += [
        "",
        f"![error and latency]({figs['own']})",
        "",
        "*Figure 4.2 — max image error (top, × = lost) and response latency (bottom) against the robot's speed, "
        f"own gains, with (dotted) and without the feed-forward.* Command: `{command}`.",
        "",
        f"![error and latency, same gain]({figs['same']})",
        "",
        f"*Figure 4.3 — the same with every mode at λ = {g['classical']:g} /s.* Command: `{command}`.",
        "",
        f"![example]({figs['example']})",
        "",
    ]
    speed, accel = example_speed(res)
    out += [
        f"*Figure 4.4 — image error over time at {speed:g} m/s, {accel:g} m/s² (own gains): stages shaded, motion "
        "onset (red dashes), the first camera motion (blue dots), red dots where the target was outside the "
        f"active camera's image.* Command: `{command}`.",
        "",
    ]
    for accel in accels:
        for title, sets in (("own gains, with and without feed-forward", ("own", "own+ff")), ("same gain", ("same",))):
            out += [f"**Table 4.6 — every run at {accel:g} m/s², {title}** (switches: stage switch times in s).", ""]
            out.append(
                md_table(
                    ["speed (m/s)", "mode", "lost", "max px", "rms px", "latency (ms)", "switches (s)", "reversals"],
                    _detail_rows(res, sets, accel),
                )
            )
            out.append("")
    return "\n".join(out)


def finish(p: SuddenStartParams, value: dict, out_dir: Path, command: str) -> tuple[dict, str]:
    res = analyse(p, value, out_dir)
    figs = {
        "envelope": "sudden_start_envelope.png",
        "own": "sudden_start_error_latency_own.png",
        "same": "sudden_start_error_latency_same.png",
        "example": "sudden_start_example.png",
    }
    plot_envelope(res, out_dir / figs["envelope"])
    plot_error_latency(res, "own", out_dir / figs["own"])
    plot_error_latency(res, "same", out_dir / figs["same"])
    plot_example(res, out_dir, out_dir / figs["example"])
    res["figures"] = figs
    return res, markdown(res, figs, command)
