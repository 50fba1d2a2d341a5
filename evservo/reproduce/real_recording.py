"""Section 5: the pipeline's clusters and AVF over time on real DVS128 recordings.

Each recording of ``../shared/data/dvs128/`` named in the parameters is replayed with
:func:`evservo.runs.replay.replay` (1 ms packets, statistics per ``window_us``) with the band a
hand-moved pen wants (τ1 = 5 ms, τ2 = 60 ms; ``evservo replay`` documents it); the replay's own
summary and PNGs go to ``real_<stem>/`` and a figure of the four AVF per window over time beside
them. The section says so and is otherwise empty when the folder is absent (a fresh clone).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from ..runs.plans import Task
from .common import POINT_NAMES, cell, md_table, save_figure
from .params import RealRecordingParams

DATA_DIR = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "dvs128"
"""``../shared/data/dvs128`` from the checkout's root, as the benchmarks and tests look for it."""
POINT_COLOURS = ("#d62728", "#1f77b4", "#ff7f0e", "#2ca02c")


def replay_command(path: Path, p: RealRecordingParams, out: str) -> str:
    return f"evservo replay {path} --tau1 {p.tau1_us} --tau2 {p.tau2_us} --window-us {p.window_us} --out {out}"


def run(path: str, tau1_us: int, tau2_us: int, window_us: int, out_dir: str) -> dict:
    """Replay ``path``, write its summary.json and PNGs into ``out_dir`` and return the summary."""
    from dataclasses import replace

    from ..pipeline import PipelineConfig
    from ..runs.replay import ReplayConfig, replay, summary_dict, write_replay

    base = PipelineConfig()
    cfg = replace(base, classify=replace(base.classify, tau1_us=tau1_us, tau2_us=tau2_us))
    result = replay(path, cfg, ReplayConfig(window_us=window_us), progress=False)
    write_replay(result, out_dir)
    return summary_dict(result)


def plan(p: RealRecordingParams, out_dir: Path):
    present = [DATA_DIR / f for f in p.files if (DATA_DIR / f).is_file()]
    jobs = [
        Task(
            f.name,
            "evservo.reproduce.real_recording:run",
            dict(
                path=str(f),
                tau1_us=p.tau1_us,
                tau2_us=p.tau2_us,
                window_us=p.window_us,
                out_dir=str(out_dir / f"real_{f.stem}"),
            ),
        )
        for f in present
    ]
    res = yield jobs
    return {
        "files": [str(f) for f in present],
        "missing": [f for f in p.files if not (DATA_DIR / f).is_file()],
        "summaries": res,
    }


def _avf_rows(summary: dict) -> tuple[np.ndarray, np.ndarray]:
    wins = summary["windows"]
    t0 = wins[0]["t_start_us"] if wins else 0
    t = np.array([(w["t_end_us"] - t0) * 1e-6 for w in wins])
    pts = np.full((len(wins), 4, 2), np.nan)
    for i, w in enumerate(wins):
        if w["avf"] is not None:
            pts[i] = np.asarray(w["avf"]["points_px"], dtype=float)
    return t, pts


def plot_avf(summary: dict, path: Path) -> Path:
    t, pts = _avf_rows(summary)
    width, height = summary["source"]["sensor_size"]
    band = np.array(summary["band_clusters_over_time"])
    fig, axes = plt.subplots(3, 1, figsize=(9, 6.8), sharex=True)
    axes[0].step(t, band, where="post", color="#2ca02c", label="band clusters (most live in the window)")
    axes[0].set_ylabel("clusters")
    axes[0].legend(fontsize=7)
    for k in range(4):
        axes[1].plot(t, pts[:, k, 0], ".", ms=3, color=POINT_COLOURS[k], label=POINT_NAMES[k])
        axes[2].plot(t, pts[:, k, 1], ".", ms=3, color=POINT_COLOURS[k], label=POINT_NAMES[k])
    axes[1].set_ylim(0, width - 1)
    axes[2].set_ylim(height - 1, 0)
    axes[1].set_ylabel("x (px)")
    axes[2].set_ylabel("y (px)")
    axes[1].legend(fontsize=7, ncol=4)
    axes[2].set_xlabel("time since the first event (s)")
    fig.suptitle(f"{Path(summary['source']['file']).name}: band clusters and the window's last AVF over time")
    fig.tight_layout()
    return save_figure(fig, path)


def finish(p: RealRecordingParams, value: dict, out_dir: Path, command: str) -> tuple[dict, str]:
    md = ["## 6. The real recording: clusters and AVF on DVS128 data", ""]
    if not value["files"]:
        md.append(
            f"Skipped: {DATA_DIR} holds none of {', '.join(p.files)} (the recordings are not part of the repository)."
        )
        return {"skipped": True, "data_dir": str(DATA_DIR), "recordings": []}, "\n".join(md + [""])
    md.append(
        f"Replay at full speed in 1 ms packets, band τ1 = {p.tau1_us / 1e3:g} ms, τ2 = {p.tau2_us / 1e3:g} ms, "
        f"statistics per {p.window_us / 1e3:g} ms window. Command: `{command}`; the same replay alone: "
        + "; ".join(f"`{replay_command(Path(f), p, 'DIR')}`" for f in value["files"])
        + "."
    )
    recs, rows = [], []
    for f in value["files"]:
        name = Path(f).name
        s = value["summaries"][name]
        sub = f"real_{Path(f).stem}"
        fig = f"{sub}/avf_over_time.png"
        plot_avf(s, out_dir / fig)
        tr = s["transitions"]
        dur = (s["windows"][-1]["t_end_us"] - s["windows"][0]["t_start_us"]) * 1e-6 if s["windows"] else 0.0
        rec = {
            "file": f,
            "name": name,
            "duration_s": dur,
            "events_read": s["events_read"],
            "events_kept": s["events_kept"],
            "kept_percent": 100.0 * s["kept_fraction"],
            "transitions": tr,
            "n_windows": s["n_windows"],
            "windows_with_band_clusters": s["windows_with_band_clusters"],
            "windows_with_avf": s["windows_with_avf"],
            "replay_meps": (s["run"]["events_per_s"] or 0) / 1e6,
            "summary_file": f"{sub}/summary.json",
            "figures": {
                "avf": fig,
                "tracks": f"{sub}/cluster_tracks.png",
                "windows": f"{sub}/event_windows.png",
                "dt": f"{sub}/dt_histogram.png",
            },
        }
        recs.append(rec)
        rows.append(
            [
                name,
                cell(dur, 2),
                cell(rec["events_read"], 0),
                cell(rec["kept_percent"], 1),
                cell(tr["fast"], 0),
                cell(tr["band"], 0),
                cell(tr["slow"], 0),
                cell(rec["n_windows"], 0),
                cell(rec["windows_with_band_clusters"], 0),
                cell(rec["windows_with_avf"], 0),
                cell(rec["replay_meps"], 2),
            ]
        )
    md += [
        "",
        "**Table 6.1 — the pipeline on the real recordings.**",
        "",
        md_table(
            [
                "recording",
                "duration (s)",
                "events",
                "kept (%)",
                "fast tr.",
                "band tr.",
                "slow tr.",
                "windows",
                "windows with band clusters",
                "windows with an AVF",
                "replay speed (Meps)",
            ],
            rows,
        ),
        "",
    ]
    for i, rec in enumerate(recs, start=1):
        figs = rec["figures"]
        md += [
            f"![event windows]({figs['windows']})",
            "",
            f"*Figure 6.{i}a — {rec['name']}: the filtered events of the windows with the most band transitions, the "
            f"clusters live at each window's end (solid: band) and the window's last AVF.* Command: `{command}`.",
            "",
            f"![tracks]({figs['tracks']})",
            "",
            f"*Figure 6.{i}b — {rec['name']}: events per window, then x and y of the live band clusters (colour = id) "
            f"with the AVF centre over time.* Command: `{command}`.",
            "",
            f"![avf]({figs['avf']})",
            "",
            f"*Figure 6.{i}c — {rec['name']}: band clusters per window and the four AVF over time.* "
            f"Command: `{command}`.",
            "",
            f"![dt]({figs['dt']})",
            "",
            f"*Figure 6.{i}d — {rec['name']}: Δt of every transition, the band shaded.* Command: `{command}`.",
            "",
        ]
    return {
        "skipped": False,
        "data_dir": str(DATA_DIR),
        "tau1_us": p.tau1_us,
        "tau2_us": p.tau2_us,
        "window_us": p.window_us,
        "recordings": recs,
        "missing": value["missing"],
    }, "\n".join(md)
