"""Section 4's figures: the envelope, error and latency against speed, example error traces."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from .common import save_figure, shade_stages
from .sudden_start import SERIES, config_of, gain_configs

MODE_COLOURS = {"auto": "#1f77b4", "events": "#2ca02c", "classical": "#d62728"}
SET_STYLES = {"own": "-", "own+ff": ":", "same": "--"}


def plot_envelope(res: dict, path: Path) -> Path:
    accels = res["params"]["accels_m_s2"]
    fig, axes = plt.subplots(1, len(accels), figsize=(5.2 * len(accels), 3.8), squeeze=False)
    labels = [f"{m}\n{g}" for g, m in SERIES]
    for ax, accel in zip(axes[0], accels):
        env = [e for e in res["envelopes"] if e["accel_m_s2"] == accel]
        vals = [e["fastest_tracked_m_s"] or 0.0 for e in env]
        lost = [e["first_lost_m_s"] for e in env]
        colours = [MODE_COLOURS[e["mode"]] for e in env]
        hatches = ["" if e["gain_set"] == "own" else ("..") if e["gain_set"] == "own+ff" else "//" for e in env]
        bars = ax.bar(range(len(env)), vals, color=colours, edgecolor="k")
        for b, h in zip(bars, hatches):
            b.set_hatch(h)
        for i, v in enumerate(lost):
            if v is not None:
                ax.plot(i, v, "kx", ms=8)
        ax.set_xticks(range(len(env)), labels, fontsize=7)
        ax.set_ylabel("fastest start tracked (m/s); × first lost")
        ax.set_title(f"acceleration {accel:g} m/s²")
        ax.set_ylim(0, max(res["params"]["speeds_m_s"]) * 1.1)
    fig.suptitle("Envelope of the sudden start: fastest grid speed with no loss at or below it")
    fig.tight_layout()
    return save_figure(fig, path)


def plot_error_latency(res: dict, gset: str, path: Path) -> Path:
    accels = res["params"]["accels_m_s2"]
    fig, axes = plt.subplots(2, len(accels), figsize=(5.5 * len(accels), 6.5), squeeze=False)
    runs = res["runs"]
    configs = gain_configs(res["gains"])
    for j, accel in enumerate(accels):
        for sset, mode in SERIES:
            if sset not in (gset, gset + "+ff"):
                continue
            lam, lc, ff = configs[(sset, mode)]
            rs = sorted(
                (
                    r
                    for r in runs
                    if r["mode"] == mode
                    and r["accel_m_s2"] == accel
                    and r["lambda_per_s"] == lam
                    and r["lambda_classical_per_s"] == lc
                    and r["feedforward"] == ff
                ),
                key=lambda r: r["speed_m_s"],
            )
            v = [r["speed_m_s"] for r in rs]
            style = SET_STYLES[sset]
            lbl = f"{mode}{' + ff' if ff else ''} (λ {lam:g})"
            axes[0, j].plot(
                v, [r["max_error_px"] for r in rs], style, marker="o", ms=3, color=MODE_COLOURS[mode], label=lbl
            )
            lv = [r["speed_m_s"] for r in rs if r["lost"]]
            axes[0, j].plot(lv, [r["max_error_px"] for r in rs if r["lost"]], "x", ms=9, color=MODE_COLOURS[mode])
            lat = [np.nan if r["response_latency_ms"] is None else r["response_latency_ms"] for r in rs]
            axes[1, j].plot(v, lat, style, marker="o", ms=3, color=MODE_COLOURS[mode], label=lbl)
        axes[0, j].set_title(f"{gset} gains, acceleration {accel:g} m/s²")
        axes[0, j].set_ylabel("max image error (DVS px); × lost")
        axes[1, j].set_ylabel("response latency (ms)")
        axes[1, j].set_xlabel("robot top speed (m/s)")
        axes[0, j].legend(fontsize=7)
    fig.tight_layout()
    return save_figure(fig, path)


def example_speed(res: dict) -> tuple[float, float]:
    """The speed (and acceleration) of the example traces: the first speed classical loses at the
    highest acceleration ('own' gains), else the fastest speed of the grid."""
    accel = max(res["params"]["accels_m_s2"])
    env = {e["mode"]: e for e in res["envelopes"] if e["gain_set"] == "own" and e["accel_m_s2"] == accel}
    lost = env["classical"]["first_lost_m_s"]
    return (lost if lost is not None else max(res["params"]["speeds_m_s"])), accel


def plot_example(res: dict, out_dir: Path, path: Path) -> Path:
    speed, accel = example_speed(res)
    configs = gain_configs(res["gains"])
    fig, axes = plt.subplots(3, 1, figsize=(8, 7.5), sharex=True)
    for ax, mode in zip(axes, ("auto", "events", "classical")):
        config = (mode, speed, accel, *configs[("own", mode)])
        rec = next(r for r in res["runs"] if config_of(r) == config)
        tr = np.load(out_dir / rec["trace_file"])
        shade_stages(ax, tr["time_s"], tr["stage"])
        ax.plot(tr["time_s"], tr["error_px"], "k-", lw=1.2, label="error of the true centre")
        lost = tr["lost"]
        if lost.any():
            ax.plot(tr["time_s"][lost], tr["error_px"][lost], "r.", ms=3, label="target outside the active image")
        ax.axvline(rec["motion_onset_s"], color="r", ls="--", lw=1, label="motion onset")
        if rec["response_latency_s"] is not None:
            ax.axvline(
                rec["motion_onset_s"] + rec["response_latency_s"],
                color="b",
                ls=":",
                lw=1.2,
                label="camera has moved 2 mm",
            )
        ax.set_ylabel("error (DVS px)")
        ax.set_title(f"{mode}: λ {rec['lambda_per_s']:g}, λ_classical {rec['lambda_classical_per_s']:g}", fontsize=9)
        ax.legend(fontsize=7, loc="upper left")
    axes[-1].set_xlabel("sim time (s)")
    fig.suptitle(f"Sudden start at {speed:g} m/s, {accel:g} m/s² (own gains)")
    fig.tight_layout()
    return save_figure(fig, path)
