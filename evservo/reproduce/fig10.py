"""Section 3, figure 10: the arm held still while the robot crosses the image; the four AVF over time.

Scenario ``arm-still`` (stage 1 forced: the arm never moves; the machine still places the band
around τ_b). Per DVS packet: the AVF (P1, P2 from the medians of the tracked cluster's ON→OFF
and OFF→ON transitions, V1, V2 the virtual points) or none, and the robot's true centre in the
image. Judged over the packets where an AVF *can* exist — the robot has moved one uniform half
of its top (the first transition needs the second edge) and its centre is in the image: how
often the AVF is valid, how far its centre M (midpoint of P1 P2) is from the true centre, and
the length of its major axis P1 P2.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from ..runs.plans import Task
from .common import POINT_NAMES, cell, md_table, mean_std, robot_centres_px, robot_top_z_m, save_figure
from .figs45 import TOP_HALF_M
from .params import Fig10Params

TRACE = Path("traces") / "fig10.npz"
POINT_COLOURS = ("#d62728", "#1f77b4", "#ff7f0e", "#2ca02c")


def run(duration_s: float, frames: int, frame_window_us: int) -> dict:
    from ..loop import ClosedLoop, builtin

    sc = builtin("arm-still").with_overrides(duration_s=duration_s)
    loop = ClosedLoop(sc)
    size = loop.settings.pipeline.sensor_size
    top_z = robot_top_z_m(loop)
    start = sc.target.state_at(0.0)
    rows, events = [], []
    try:
        for _ in range(int(round(duration_s / loop.dt_s))):
            snap = loop.step()
            r = snap.pipeline_result
            avf = np.full((4, 2), np.nan) if r.avf is None else np.asarray(r.avf.points_px, dtype=float)
            pose = snap.robot_poses[sc.target_robot]
            rows.append(
                (
                    snap.sim_time_s,
                    avf,
                    robot_centres_px(loop, snap, top_z)[sc.target_robot],
                    float(np.hypot(pose[0] - start.x_m, pose[1] - start.y_m)),
                    snap.band_us,
                )
            )
            events.append(r.filtered)
    finally:
        loop.close()
    t = np.array([row[0] for row in rows])
    avf = np.stack([row[1] for row in rows])
    true = np.stack([row[2] for row in rows])
    moved = np.array([row[3] for row in rows])
    inside = (true[:, 0] >= 0) & (true[:, 0] <= size.width - 1) & (true[:, 1] >= 0) & (true[:, 1] <= size.height - 1)
    valid = np.isfinite(avf[:, 0, 0])
    n_win = max(1, int(round(frame_window_us * 1e-6 / loop.dt_s)))
    candidates = np.flatnonzero(valid)
    picks = candidates[np.linspace(0, candidates.size - 1, frames).round().astype(int)] if candidates.size else []
    montage = [
        {
            "step": int(i),
            "time_s": float(t[i]),
            "avf": avf[i],
            "true": true[i],
            "events": np.concatenate(events[max(0, i - n_win + 1) : i + 1]),
        }
        for i in picks
    ]
    return {
        "time_s": t,
        "avf_px": avf,
        "true_px": true,
        "moved_m": moved,
        "inside": inside,
        "valid": valid,
        "montage": montage,
        "frame_window_ms": frame_window_us / 1e3,
        "band_us": rows[-1][4],
        "sensor": (size.width, size.height),
        "duration_s": duration_s,
    }


def plan(p: Fig10Params):
    res = yield [
        Task(
            "arm-still",
            "evservo.reproduce.fig10:run",
            dict(duration_s=p.duration_s, frames=p.frames, frame_window_us=p.frame_window_us),
        )
    ]
    return res["arm-still"]


def analyse(value: dict) -> dict:
    can = value["inside"] & (value["moved_m"] >= TOP_HALF_M)
    ok = can & value["valid"]
    avf = value["avf_px"]
    centre = 0.5 * (avf[:, 0] + avf[:, 1])
    err = np.linalg.norm(centre - value["true_px"], axis=1)[ok]
    axis = np.linalg.norm(avf[:, 0] - avf[:, 1], axis=1)[ok]
    a_mean, a_std = mean_std(axis)
    return {
        "duration_s": value["duration_s"],
        "packets": int(value["time_s"].size),
        "packets_possible": int(can.sum()),
        "packets_valid": int(ok.sum()),
        "valid_percent": 100.0 * ok.sum() / can.sum() if can.sum() else None,
        "centre_error_mean_px": float(err.mean()) if err.size else None,
        "centre_error_rms_px": float(np.sqrt(np.mean(err**2))) if err.size else None,
        "centre_error_max_px": float(err.max()) if err.size else None,
        "axis_length_mean_px": a_mean,
        "axis_length_std_px": a_std,
        "tau1_ms": value["band_us"][0] / 1e3,
        "tau2_ms": value["band_us"][1] / 1e3,
        "trace_file": str(TRACE),
    }


def plot_over_time(value: dict, path: Path) -> Path:
    t, avf, true = value["time_s"], value["avf_px"], value["true_px"]
    w, h = value["sensor"]
    fig = plt.figure(figsize=(11, 5.6))
    grid = fig.add_gridspec(2, 2, width_ratios=(2.2, 1))
    ax_x, ax_y, ax_img = fig.add_subplot(grid[0, 0]), fig.add_subplot(grid[1, 0]), fig.add_subplot(grid[:, 1])
    for k in range(4):
        ax_x.plot(t, avf[:, k, 0], ".", ms=2.5, color=POINT_COLOURS[k], label=POINT_NAMES[k])
        ax_y.plot(t, avf[:, k, 1], ".", ms=2.5, color=POINT_COLOURS[k], label=POINT_NAMES[k])
        ax_img.plot(avf[:, k, 0], avf[:, k, 1], ".", ms=2, color=POINT_COLOURS[k], label=POINT_NAMES[k])
    ax_x.plot(t, true[:, 0], "k-", lw=1, label="true centre")
    ax_y.plot(t, true[:, 1], "k-", lw=1, label="true centre")
    ax_img.plot(true[:, 0], true[:, 1], "k-", lw=1, label="true centre")
    ax_x.set_ylim(0, w - 1)
    ax_y.set_ylim(h - 1, 0)
    ax_x.set_ylabel("x (px)")
    ax_y.set_ylabel("y (px)")
    ax_y.set_xlabel("sim time (s)")
    ax_x.legend(fontsize=7, ncol=5, loc="upper left")
    ax_img.set_xlim(0, w - 1)
    ax_img.set_ylim(h - 1, 0)
    ax_img.set_aspect("equal")
    ax_img.set_xlabel("x (px)")
    ax_img.set_ylabel("y (px)")
    ax_img.set_title("path in the image", fontsize=9)
    fig.suptitle("The four AVF over time with the arm still")
    fig.tight_layout()
    return save_figure(fig, path)


def plot_montage(value: dict, path: Path) -> Path:
    frames = value["montage"]
    n = max(1, len(frames))
    cols = min(n, 3)
    rows = -(-n // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.4 * cols, 3.5 * rows), squeeze=False)
    for ax in axes.ravel()[len(frames) :]:
        ax.axis("off")
    for ax, f in zip(axes.ravel(), frames):
        ev = f["events"]
        ax.plot(ev["x"][ev["p"] == 1], ev["y"][ev["p"] == 1], ".", ms=1.5, color="#ff7f0e")
        ax.plot(ev["x"][ev["p"] == 0], ev["y"][ev["p"] == 0], ".", ms=1.5, color="#1f77b4")
        a = f["avf"]
        ax.plot(a[:2, 0], a[:2, 1], "k-", lw=1.2)
        ax.plot(a[2:, 0], a[2:, 1], "k:", lw=1.2)
        for k in range(4):
            ax.plot(*a[k], "o", ms=5, color=POINT_COLOURS[k], mec="k")
        ax.plot(*f["true"], "k+", ms=12, mew=2)
        ax.set_xlim(0, value["sensor"][0] - 1)
        ax.set_ylim(value["sensor"][1] - 1, 0)
        ax.set_aspect("equal")
        ax.set_title(f"t = {f['time_s']:.2f} s", fontsize=9)
        ax.tick_params(labelsize=7)
    fig.suptitle(
        f"Filtered events (ON orange, OFF blue) of the last {value['frame_window_ms']:g} ms with the AVF:\n"
        "P1 red, P2 blue (major axis, solid), V1 orange, V2 green (virtual, dotted); + true centre",
        fontsize=9,
    )
    fig.tight_layout()
    return save_figure(fig, path)


def finish(value: dict, out_dir: Path, command: str) -> tuple[dict, str]:
    res = analyse(value)
    (out_dir / TRACE).parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(
        out_dir / TRACE, **{k: value[k] for k in ("time_s", "avf_px", "true_px", "moved_m", "inside", "valid")}
    )
    figs = {"time": "fig10_avf_over_time.png", "montage": "fig10_avf_frames.png"}
    plot_over_time(value, out_dir / figs["time"])
    plot_montage(value, out_dir / figs["montage"])
    res["figures"] = figs
    md = [
        "## 3. Figure 10: the arm still, the four AVF over time",
        "",
        f"Scenario `arm-still`, {res['duration_s']:g} simulated s: the robot crosses the whole image at 0.2 m/s "
        f"under the still arm (band placed by stage 1 at τ1 = {res['tau1_ms']:.1f} ms, τ2 = {res['tau2_ms']:.1f} ms). "
        f"Command: `{command}`.",
        "",
        f"![AVF frames]({figs['montage']})",
        "",
        "*Figure 3.1 (paper's fig. 10a) — filtered events and the AVF at evenly spaced packets with a valid AVF.* "
        "Command: `" + command + "`.",
        "",
        f"![AVF over time]({figs['time']})",
        "",
        "*Figure 3.2 (paper's fig. 10b) — x and y of P1, P2, V1, V2 over time and their path in the image, with the "
        "robot's true centre (black).* Command: `" + command + "`.",
        "",
        "**Table 3.1 — the AVF with the arm still** (possible = the robot has moved one half-top and is in view).",
        "",
        md_table(
            [
                "packets",
                "possible",
                "AVF valid",
                "valid (%)",
                "centre error mean (px)",
                "centre error rms (px)",
                "centre error max (px)",
                "axis length mean (px)",
                "axis length std (px)",
            ],
            [
                [
                    cell(res["packets"], 0),
                    cell(res["packets_possible"], 0),
                    cell(res["packets_valid"], 0),
                    cell(res["valid_percent"], 1),
                    cell(res["centre_error_mean_px"], 1),
                    cell(res["centre_error_rms_px"], 1),
                    cell(res["centre_error_max_px"], 1),
                    cell(res["axis_length_mean_px"], 1),
                    cell(res["axis_length_std_px"], 1),
                ]
            ],
        ),
        "",
    ]
    return res, "\n".join(md)
