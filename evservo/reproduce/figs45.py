"""Section 1, figures 4–5: two robots at speeds 3× apart cross the view of the still arm.

Scenario ``two-robots`` (the arm held in stage 1, band fixed at τ1 = 0.52 s between the robots'
transition times 0.09 m / v: 0.3 s for the fast robot, 0.9 s for the slow one). Per window of
``window_us`` (a 'frame' of figure 5): raw and filtered events, and per robot the transitions of
its speed class that joined a cluster, how many of them lie nearer that robot than the other
(purity), and how far the class's biggest live cluster is from the robot's true centre (px).
A window counts for a robot (is *active*) when the robot had moved at least one uniform half of
its top by the window's start (before that no pixel can have a transition: Δt = L / v) and its
centre is inside the image at the window's end; the paper likewise erases the first and last frames.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from ..pipeline.classify import CLASS_NAMES
from ..runs.plans import Task
from .common import cell, md_table, mean_std, robot_centres_px, robot_top_z_m, save_figure
from .params import Figs45Params

TOP_HALF_M = 0.09
"""Length of a uniform half of the robots' two-tone top (m; ``assets/urdf/make_urdf.py``)."""

TRACE = Path("traces") / "figs45.npz"


def _expected_class(speed_m_s: float, tau1_us: int, tau2_us: int) -> int:
    dt_us = TOP_HALF_M / speed_m_s * 1e6
    return 0 if dt_us < tau1_us else (1 if dt_us <= tau2_us else 2)


def run(duration_s: float, window_us: int, image_window_us: int) -> dict:
    """Step the scenario and gather, per window, the counts and centre errors (module docstring)."""
    from ..loop import ClosedLoop, builtin

    sc = builtin("two-robots").with_overrides(duration_s=duration_s)
    loop = ClosedLoop(sc)
    dt_us = int(round(loop.dt_s * 1e6))
    if window_us % dt_us:
        raise ValueError(f"Figs45Params.window_us must be a multiple of the DVS period {dt_us} µs, got {window_us}")
    cfg, size = loop.settings.pipeline.classify, loop.settings.pipeline.sensor_size
    speeds = [r.max_speed_m_s for r in sc.robots]
    classes = [_expected_class(v, cfg.tau1_us, cfg.tau2_us) for v in speeds]
    top_z = robot_top_z_m(loop)
    steps = int(round(duration_s / loop.dt_s))
    raw, trans, rows = [], [], []
    try:
        for _ in range(steps):
            snap = loop.step()
            res = snap.pipeline_result
            centres = robot_centres_px(loop, snap, top_z)
            big = []
            for c in classes:  # the class's biggest live cluster at the step's end
                cl = res.clusters[res.clusters["cls"] == c]
                big.append(
                    (np.nan, np.nan)
                    if cl.size == 0
                    else (float(cl["x"][np.argmax(cl["count"])]), float(cl["y"][np.argmax(cl["count"])]))
                )
            rows.append(
                (
                    res.t_us,
                    len(res.events),
                    len(res.filtered),
                    centres,
                    np.array(big),
                    np.asarray(snap.robot_poses, dtype=float)[:, :2],
                )
            )
            raw.append(res.events)
            tr = res.transitions
            step = np.full(len(tr), len(rows) - 1)
            trans.append(
                np.column_stack((tr["t"], tr["x"], tr["y"], res.classes, res.cluster_ids, step)).astype(np.int64)
            )
    finally:
        loop.close()
    n_steps = len(rows)
    centres = np.stack([r[3] for r in rows])  # (steps, R, 2)
    biggest = np.stack([r[4] for r in rows])  # (steps, R, 2)
    tr = np.concatenate(trans) if trans else np.zeros((0, 6), np.int64)  # t, x, y, class, cluster id, step
    per_step = max(1, window_us // dt_us)
    n_win = n_steps // per_step

    def per_window(values):
        return np.asarray(values)[: n_win * per_step].reshape(n_win, per_step).sum(axis=1)

    ends = np.arange(per_step - 1, n_win * per_step, per_step)
    win = {
        "t_end_s": (ends + 1) * loop.dt_s,
        "raw_events": per_window([r[1] for r in rows]),
        "filtered_events": per_window([r[2] for r in rows]),
    }
    xy = np.stack([r[5] for r in rows])  # (steps, R, 2) world positions
    start_xy = np.array([[r.state_at(0.0).x_m, r.state_at(0.0).y_m] for r in sc.robots])
    travelled = np.linalg.norm(xy - start_xy[None], axis=2)
    travelled_before = np.vstack((np.zeros((1, len(speeds))), travelled))[ends - per_step + 1]  # at each window's start
    w_of_tr = tr[:, 5] // per_step
    for k, c in enumerate(classes):
        sel = (tr[:, 3] == c) & (tr[:, 4] >= 0) & (w_of_tr < n_win)
        xy = tr[sel, 1:3].astype(float)
        d = np.linalg.norm(centres[tr[sel, 5]] - xy[:, None, :], axis=2)  # to every robot's true centre
        near = np.argmin(d, axis=1) == k if d.size else np.zeros(0, bool)
        win[f"robot{k}_cluster_transitions"] = np.bincount(w_of_tr[sel], minlength=n_win)[:n_win]
        win[f"robot{k}_near_transitions"] = np.bincount(w_of_tr[sel][near], minlength=n_win)[:n_win]
        win[f"robot{k}_centre_error_px"] = np.linalg.norm(biggest[ends, k] - centres[ends, k], axis=1)
        win[f"robot{k}_true_px"] = centres[ends, k]
        u, v = centres[ends, k, 0], centres[ends, k, 1]
        in_view = (u >= 0) & (u <= size.width - 1) & (v >= 0) & (v <= size.height - 1)
        win[f"robot{k}_active"] = (travelled_before[:, k] >= TOP_HALF_M) & in_view
        win[f"robot{k}_cluster_px"] = biggest[ends, k]
    # figure 4's accumulation: the image window (whole steps) where both robots' classes are busiest
    n_img = min(n_steps, max(1, image_window_us // dt_us))
    busy = [
        np.convolve(np.bincount(tr[(tr[:, 3] == c) & (tr[:, 4] >= 0), 5], minlength=n_steps), np.ones(n_img), "valid")
        for c in classes[:2]
    ]
    first = int(np.argmax(np.minimum(*busy)))
    last = first + n_img - 1
    ev = np.concatenate(raw[first : last + 1])
    trw = tr[(tr[:, 5] >= first) & (tr[:, 5] <= last)]
    image = {
        "t0_s": first * loop.dt_s,
        "t1_s": (last + 1) * loop.dt_s,
        "raw_on": ev[ev["p"] == 1][["x", "y"]],
        "raw_off": ev[ev["p"] == 0][["x", "y"]],
        "transitions": trw,
        "robot_px": centres[last],
        "cluster_px": biggest[last],
    }
    return {
        "speeds_m_s": speeds,
        "classes": classes,
        "tau_us": (cfg.tau1_us, cfg.tau2_us),
        "window_us": window_us,
        "windows": win,
        "image": image,
        "n_robots": len(speeds),
    }


def plan(p: Figs45Params):
    res = yield [
        Task(
            "two-robots",
            "evservo.reproduce.figs45:run",
            dict(duration_s=p.duration_s, window_us=p.window_us, image_window_us=p.image_window_us),
        )
    ]
    return res["two-robots"]


def analyse(value: dict) -> dict:
    w = value["windows"]
    robots = []
    for k, c in enumerate(value["classes"]):
        counts = w[f"robot{k}_cluster_transitions"]
        act = w[f"robot{k}_active"]
        mean, std = mean_std(counts[act])
        near = w[f"robot{k}_near_transitions"][act].sum()
        err = w[f"robot{k}_centre_error_px"][act]
        err = err[np.isfinite(err)]
        robots.append(
            {
                "robot": k,
                "speed_m_s": value["speeds_m_s"][k],
                "class": c,
                "class_name": CLASS_NAMES[c],
                "expected_dt_ms": TOP_HALF_M / value["speeds_m_s"][k] * 1e3,
                "active_windows": int(act.sum()),
                "cluster_transitions_mean": mean,
                "cluster_transitions_std": std,
                "purity_percent": 100.0 * near / counts[act].sum() if counts[act].sum() else None,
                "centre_error_mean_px": float(err.mean()) if err.size else None,
                "centre_error_rms_px": float(np.sqrt(np.mean(err**2))) if err.size else None,
                "centre_error_max_px": float(err.max()) if err.size else None,
            }
        )
    act_any = w["raw_events"] > 0
    raw_mean, raw_std = mean_std(w["raw_events"][act_any])
    f_mean, f_std = mean_std(w["filtered_events"][act_any])
    return {
        "robots": robots,
        "raw_events_mean": raw_mean,
        "raw_events_std": raw_std,
        "filtered_events_mean": f_mean,
        "filtered_events_std": f_std,
        "windows": int(w["raw_events"].size),
        "window_ms": value["window_us"] / 1e3,
        "tau1_ms": value["tau_us"][0] / 1e3,
        "tau2_ms": value["tau_us"][1] / 1e3,
        "image_window_s": [value["image"]["t0_s"], value["image"]["t1_s"]],
        "trace_file": str(TRACE),
    }


def plot_fig4(value: dict, path: Path) -> Path:
    img = value["image"]
    fig, axes = plt.subplots(1, 3, figsize=(13, 4.6))
    on, off = img["raw_on"], img["raw_off"]
    axes[0].plot(on["x"], on["y"], ".", ms=1.5, color="#ff7f0e", label=f"ON ({len(on)})")
    axes[0].plot(off["x"], off["y"], ".", ms=1.5, color="#1f77b4", label=f"OFF ({len(off)})")
    axes[0].set_title("a) all events, unfiltered")
    tr = img["transitions"]
    for ax, k in zip(axes[1:], range(2)):
        c = value["classes"][k]
        sel = tr[:, 3] == c
        inc = sel & (tr[:, 4] >= 0)
        ax.plot(tr[sel & ~inc, 1], tr[sel & ~inc, 2], ".", ms=2, color="#bbbbbb", label="in no cluster")
        ax.plot(
            tr[inc, 1],
            tr[inc, 2],
            ".",
            ms=2.5,
            color="#2ca02c" if c == 1 else "#d62728",
            label=f"class {CLASS_NAMES[c]}, clustered ({int(inc.sum())})",
        )
        ax.plot(*img["cluster_px"][k], "o", mfc="none", mec="k", ms=12, label="biggest cluster's centre")
        speed = value["speeds_m_s"][k]
        ax.set_title(f"{'b' if k == 0 else 'c'}) {CLASS_NAMES[c]} class: robot at {speed:g} m/s")
    for ax in axes:
        for k in range(value["n_robots"]):
            ax.plot(*img["robot_px"][k], "k+", ms=14, mew=2, label="true centres" if k == 0 else None)
        ax.set_xlim(0, 127)
        ax.set_ylim(127, 0)
        ax.set_aspect("equal")
        ax.legend(fontsize=7, loc="lower left")
        ax.set_xlabel("x (px)")
    axes[0].set_ylabel("y (px)")
    fig.suptitle(f"Events of {img['t0_s']:.2f}–{img['t1_s']:.2f} s (arm still), split by speed class")
    fig.tight_layout()
    return save_figure(fig, path)


def plot_fig5(value: dict, res: dict, path: Path) -> Path:
    w = value["windows"]
    t = w["t_end_s"]
    fig, axes = plt.subplots(2, 1, figsize=(9, 6.5), sharex=True)
    axes[0].plot(t, w["raw_events"], "-", color="#888888", lw=1, label="all events (unfiltered)")
    for r in res["robots"]:
        k = r["robot"]
        counts = w[f"robot{k}_cluster_transitions"]
        act = w[f"robot{k}_active"]
        colour = "#d62728" if r["class"] == 0 else "#2ca02c"
        axes[0].plot(
            t,
            np.where(act, counts, np.nan),
            "o-",
            ms=3,
            color=colour,
            label=f"robot {k} ({r['speed_m_s']:g} m/s), class {r['class_name']} cluster",
        )
        if r["cluster_transitions_mean"] is not None:
            m, s = r["cluster_transitions_mean"], r["cluster_transitions_std"]
            axes[0].axhline(m, color=colour, ls="--", lw=1)
            axes[0].axhspan(m - s, m + s, color=colour, alpha=0.12)
        axes[1].plot(
            t,
            np.where(act, w[f"robot{k}_centre_error_px"], np.nan),
            "o-",
            ms=3,
            color=colour,
            label=f"robot {k}: biggest class-{r['class_name']} cluster − true centre",
        )
    axes[0].set_yscale("log")
    axes[0].set_ylabel(f"per {res['window_ms']:g} ms window")
    axes[0].legend(fontsize=7)
    axes[1].set_ylabel("centre error (px)")
    axes[1].set_xlabel("sim time (s)")
    axes[1].legend(fontsize=7)
    fig.suptitle("Events per cluster per window, mean ± std (dashes, band), and how the cluster follows its robot")
    fig.tight_layout()
    return save_figure(fig, path)


def finish(value: dict, out_dir: Path, command: str) -> tuple[dict, str]:
    res = analyse(value)
    (out_dir / TRACE).parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(out_dir / TRACE, **value["windows"])
    figs = {"fig4": "fig4_two_robots_events.png", "fig5": "fig5_events_per_cluster.png"}
    plot_fig4(value, out_dir / figs["fig4"])
    plot_fig5(value, res, out_dir / figs["fig5"])
    res["figures"] = figs
    rows = [
        [
            str(r["robot"]),
            cell(r["speed_m_s"], 2),
            cell(r["expected_dt_ms"], 0),
            r["class_name"],
            cell(r["active_windows"], 0),
            cell(r["cluster_transitions_mean"], 1),
            cell(r["cluster_transitions_std"], 1),
            cell(r["purity_percent"], 1),
            cell(r["centre_error_mean_px"], 1),
            cell(r["centre_error_rms_px"], 1),
            cell(r["centre_error_max_px"], 1),
        ]
        for r in res["robots"]
    ]
    md = [
        "## 1. Figures 4–5: two robots at different known speeds",
        "",
        f"Scenario `two-robots`: the arm is held still; the band is fixed at τ1 = {res['tau1_ms']:g} ms, "
        f"τ2 = {res['tau2_ms']:g} ms, so the fast robot's transitions fall in the fast class and the slow robot's in "
        f"the band. Command: `{command}`.",
        "",
        f"![figure 4]({figs['fig4']})",
        "",
        "*Figure 1.1 (paper's fig. 4) — a) every event of the window, b) the fast class's transitions, c) the band's; "
        "+ true robot centres, ○ the class's biggest live cluster.* Command: `" + command + "`.",
        "",
        f"![figure 5]({figs['fig5']})",
        "",
        f"*Figure 1.2 (paper's fig. 5) — per {res['window_ms']:g} ms window: all events and the transitions in each "
        "robot's class cluster, with mean (dashes) ± std (band); below, the distance of the class's biggest cluster "
        "from the robot's true centre.* Command: `" + command + "`.",
        "",
        f"**Table 1.1 — events per cluster per window and how the cluster follows its robot** "
        f"({res['windows']} windows of {res['window_ms']:g} ms; all events per window: "
        f"{res['raw_events_mean']:.1f} ± {res['raw_events_std']:.1f} unfiltered, "
        f"{res['filtered_events_mean']:.1f} ± {res['filtered_events_std']:.1f} after the noise filter; purity = "
        "share of the class's clustered transitions nearer this robot than the other).",
        "",
        md_table(
            [
                "robot",
                "speed (m/s)",
                "Δt = half-top / v (ms)",
                "class",
                "active windows",
                "transitions mean",
                "transitions std",
                "purity (%)",
                "centre error mean (px)",
                "centre error rms (px)",
                "centre error max (px)",
            ],
            rows,
        ),
        "",
    ]
    return res, "\n".join(md)
