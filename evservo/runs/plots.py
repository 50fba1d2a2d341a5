"""PNG plots of a headless run and of a comparison (matplotlib, Agg backend: no display needed).

- ``error.png``: image error of the true target centre over time (DVS px), stages shaded;
- ``features.png``: the feature trajectories in the image (per source), s_d marked;
- ``dt_histograms.png``: the Δt histogram of the transitions, one per stage;
- ``compare.png`` (:func:`plot_compare`): max error and response latency against speed, per mode.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..pipeline.features import POINT_NAMES  # noqa: E402
from .figures import save_figure, shade_stages, stage_label  # noqa: E402


def plot_run(result, out_dir: Path | str) -> list[Path]:
    """Write the three PNGs of one run into ``out_dir``; returns their paths."""
    out = Path(out_dir)
    tr, summary = result.trace.arrays, result.summary
    t, stage = tr["time_s"], tr["stage"]
    paths = []

    fig, ax = plt.subplots(figsize=(8, 3.5))
    shade_stages(ax, t, stage)
    ax.plot(t, tr["error_px"], "k-", lw=1.2, label="error of the true centre")
    if summary.get("motion_onset_s") is not None:
        ax.axvline(summary["motion_onset_s"], color="r", ls="--", lw=1, label="motion onset")
    ax.set_xlabel("sim time (s)")
    ax.set_ylabel("image error (DVS px)")
    ax.set_title(f"{summary['scenario']} · {summary['mode']} · lost={summary['lost']}")
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    paths.append(save_figure(fig, out / "error.png"))

    fig, axes = plt.subplots(1, 2, figsize=(10, 4.2))
    for ax, src, name, size in (
        (axes[0], 0, "event camera (DVS px)", (128, 128)),
        (axes[1], 1, "frame camera (px)", (320, 240)),
    ):
        sel = tr["active_camera"] == src
        s = tr["s_px"][sel]
        for k in range(4):
            ax.plot(s[:, k, 0], s[:, k, 1], ".", ms=2, label=POINT_NAMES[k])
        sd = tr["s_d_px"][sel]
        if sd.size and np.isfinite(sd).any():
            last = sd[np.isfinite(sd[:, 0, 0])][-1]
            ax.plot(last[:, 0], last[:, 1], "k+", ms=10, label="s_d")
        ax.set_xlim(0, size[0] - 1)
        ax.set_ylim(size[1] - 1, 0)
        ax.set_aspect("equal")
        ax.set_title(name)
        ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    paths.append(save_figure(fig, out / "features.png"))

    fig, ax = plt.subplots(figsize=(7, 3.5))
    dt, dst = tr["dt_us"], tr["dt_stage"]
    edges = np.logspace(2, 6.7, 48)
    for st in (1, 2, 3):
        vals = dt[dst == st]
        if vals.size:
            ax.hist(vals, bins=edges, histtype="step", lw=1.5, label=f"{stage_label(st)} ({vals.size})")
    ax.set_xscale("log")
    ax.set_xlabel("transition time Δt (µs)")
    ax.set_ylabel("transitions")
    if dt.size:
        ax.legend(fontsize=8)
    else:  # a classical run reads no events: say so rather than leave an empty frame
        ax.set_xlim(edges[0], edges[-1])
        ax.text(0.5, 0.5, "no transitions in this run", ha="center", va="center", transform=ax.transAxes)
    fig.tight_layout()
    paths.append(save_figure(fig, out / "dt_histograms.png"))
    return paths


def plot_compare(rows: list[dict], path: Path | str) -> Path:
    """Max error and response latency against speed, one line per mode; lost runs marked ×."""
    path = Path(path)
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    for mode in sorted({r["mode"] for r in rows}):
        rs = sorted((r for r in rows if r["mode"] == mode), key=lambda r: r["speed_m_s"])
        v = [r["speed_m_s"] for r in rs]
        (line,) = axes[0].plot(v, [r["max_error_px"] for r in rs], "o-", label=mode)
        lost = [r for r in rs if r["lost"]]
        axes[0].plot(
            [r["speed_m_s"] for r in lost], [r["max_error_px"] for r in lost], "x", ms=12, color=line.get_color()
        )
        lat = [np.nan if r["response_latency_s"] is None else 1000 * r["response_latency_s"] for r in rs]
        axes[1].plot(v, lat, "o-", label=mode)
    axes[0].set_ylabel("max image error (DVS px); × = lost")
    axes[1].set_ylabel("response latency (ms)")
    for ax in axes:
        ax.set_xlabel("robot speed (m/s)")
        ax.legend()
    fig.tight_layout()
    return save_figure(fig, path)
