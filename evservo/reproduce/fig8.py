"""Section 2, figure 8: the Δt histogram at the three phases of a sudden start in ``auto`` mode.

The pipeline's own rolling histogram (window, log bins and flatness rule of
:class:`~evservo.pipeline.config.HistogramConfig`) is taken at three packets:

a. *robot moving, arm still*: the packet whose histogram moves the machine to stage 2 (the arm
   has not moved yet);
b. *arm following*: the middle of the stage-2 packets during which the robot still moves;
c. *arm caught up*: the packet at which the AVF began to count as lost before the switch to
   stage 3 (switch time − ``lost_hold_s``); the last packet when there is no such switch.

The flatness measure is ``peak · bins / n`` — the peak bin over its share under a uniform spread —
with ``n`` the in-range transitions of the window: flat when ``n < min_count`` or the measure is
below ``peak_ratio``. The stage machine also counts the AVF lost when fewer than
``min_band_transitions`` fall in the band within ``band_window_s``; both are plotted over time.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from ..runs.plans import Task
from .common import cell, md_table, save_figure, shade_stages
from .params import Fig8Params

PHASES = ("a", "b", "c")
PHASE_NAMES = {"a": "robot moving, arm still", "b": "arm following", "c": "arm caught up"}
TRACE = Path("traces") / "fig8.npz"


def run(speed_m_s: float, duration_s: float) -> dict:
    """Step a sudden start in auto mode; per step the histogram and what the stage machine reads."""
    from ..loop import ClosedLoop, sudden_start

    sc = sudden_start(speed_m_s).with_overrides(mode="auto", duration_s=duration_s)
    loop = ClosedLoop(sc)
    s = loop.settings
    rows = []
    try:
        for _ in range(int(round(duration_s / loop.dt_s))):
            snap = loop.step()
            r = snap.pipeline_result
            rows.append(
                (
                    snap.sim_time_s,
                    snap.stage,
                    r.histogram_counts.copy(),
                    r.tau_b_us,
                    r.histogram_flat,
                    snap.band_us,
                    int(r.class_counts[1]),
                    np.array(snap.robot_poses[0][:2], dtype=float),
                    snap.stage_reason,
                )
            )
        edges = np.asarray(r.histogram_edges_us, dtype=float)
    finally:
        loop.close()
    h = s.pipeline.histogram
    robot_xy = np.stack([row[7] for row in rows])
    return {
        "time_s": np.array([row[0] for row in rows]),
        "stage": np.array([row[1] for row in rows], np.int8),
        "counts": np.stack([row[2] for row in rows]),
        "edges_us": edges,
        "tau_b_us": np.array([np.nan if row[3] is None else row[3] for row in rows]),
        "flat": np.array([row[4] for row in rows]),
        "band_us": np.array([row[5] for row in rows], dtype=float),
        "n_band_packet": np.array([row[6] for row in rows]),
        "reason": [row[8] for row in rows],
        "robot_moving": np.r_[False, np.linalg.norm(np.diff(robot_xy, axis=0), axis=1) > 1e-7],
        "min_count": h.min_count,
        "peak_ratio": h.peak_ratio,
        "window_us": h.window_us,
        "lost_hold_s": s.stages.lost_hold_s,
        "band_window_s": s.stages.band_window_s,
        "min_band_transitions": s.stages.min_band_transitions,
        "dt_s": loop.dt_s,
        "speed_m_s": speed_m_s,
        "duration_s": duration_s,
    }


def plan(p: Fig8Params):
    res = yield [
        Task("sudden-start-auto", "evservo.reproduce.fig8:run", dict(speed_m_s=p.speed_m_s, duration_s=p.duration_s))
    ]
    return res["sudden-start-auto"]


def flatness(counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per row of ``counts`` (steps, bins): ``n`` in range and the measure ``peak · bins / n`` (0 when n = 0)."""
    n = counts.sum(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        measure = np.where(n > 0, counts.max(axis=1) * counts.shape[1] / np.maximum(n, 1), 0.0)
    return n, measure


def band_window_counts(value: dict) -> np.ndarray:
    """In-band transitions within the stage machine's ``band_window_s`` ending at each step."""
    k = max(1, int(round(value["band_window_s"] / value["dt_s"])))
    c = np.cumsum(np.concatenate(([0], value["n_band_packet"])))
    idx = np.arange(1, c.size)
    return c[idx] - c[np.maximum(idx - k, 0)]


def phase_steps(value: dict) -> dict:
    """Step index of each phase (module docstring); None when the run never reached stage 2."""
    st, t = value["stage"], value["time_s"]
    in2 = np.flatnonzero(st == 2)
    if in2.size == 0:
        return {k: None for k in PHASES}
    a = int(in2[0])
    to3 = np.flatnonzero((st[1:] == 3) & (st[:-1] == 2))
    if to3.size:
        c = int(np.searchsorted(t, t[to3[0] + 1] - value["lost_hold_s"] - 1e-9))
    else:
        c = int(in2[-1])
    following = in2[(in2 > a) & (in2 < c) & value["robot_moving"][in2]]
    b = int(following[following.size // 2]) if following.size else (a + c) // 2
    return {"a": a, "b": b, "c": c}


def analyse(value: dict) -> dict:
    n, measure = flatness(value["counts"])
    nb = band_window_counts(value)
    steps = phase_steps(value)
    phases = []
    for k in PHASES:
        i = steps[k]
        if i is None:
            continue
        phases.append(
            {
                "phase": k,
                "name": PHASE_NAMES[k],
                "step": i,
                "time_s": float(value["time_s"][i]),
                "stage": int(value["stage"][i]),
                "n_in_range": int(n[i]),
                "flatness_measure": float(measure[i]),
                "flat": bool(value["flat"][i]),
                "tau_b_ms": None if np.isnan(value["tau_b_us"][i]) else value["tau_b_us"][i] / 1e3,
                "tau1_ms": value["band_us"][i, 0] / 1e3,
                "tau2_ms": value["band_us"][i, 1] / 1e3,
                "band_transitions_in_window": int(nb[i]),
            }
        )
    at = np.flatnonzero(value["stage"][1:] != value["stage"][:-1]) + 1
    switches = [float(value["time_s"][i]) for i in at]
    return {
        "speed_m_s": value["speed_m_s"],
        "duration_s": value["duration_s"],
        "phases": phases,
        "stage_switch_times_s": switches,
        "stage_switches": [
            {"time_s": float(value["time_s"][i]), "to": int(value["stage"][i]), "reason": value["reason"][i]}
            for i in at
        ],
        "min_count": value["min_count"],
        "peak_ratio": value["peak_ratio"],
        "histogram_window_ms": value["window_us"] / 1e3,
        "bins": int(value["counts"].shape[1]),
        "min_band_transitions": value["min_band_transitions"],
        "band_window_ms": value["band_window_s"] * 1e3,
        "flat_steps_in_stage2": int(np.count_nonzero(value["flat"] & (value["stage"] == 2))),
        "trace_file": str(TRACE),
    }


def plot_histograms(value: dict, res: dict, path: Path) -> Path:
    edges = value["edges_us"] / 1e3
    fig, axes = plt.subplots(1, len(res["phases"]), figsize=(4.6 * max(1, len(res["phases"])), 3.8), squeeze=False)
    for ax, ph in zip(axes[0], res["phases"]):
        counts = value["counts"][ph["step"]]
        ax.stairs(counts, edges, fill=True, color="#7aa6d6")
        ax.axvspan(ph["tau1_ms"], ph["tau2_ms"], color="#2ca02c", alpha=0.15, label="band [τ1, τ2]")
        if ph["tau_b_ms"] is not None:
            ax.axvline(ph["tau_b_ms"], color="k", ls="--", label=f"τ_b = {ph['tau_b_ms']:.0f} ms")
        n = max(ph["n_in_range"], 1)
        ax.axhline(res["peak_ratio"] * n / res["bins"], color="r", ls=":", label="flat below this peak")
        ax.set_xscale("log")
        ax.set_xlabel("Δt (ms)")
        ax.set_title(f"{ph['phase']}) {ph['name']}, t = {ph['time_s']:.2f} s", fontsize=9)
        ax.text(
            0.02,
            0.97,
            f"n = {ph['n_in_range']}, peak·bins/n = {ph['flatness_measure']:.1f}\n"
            f"{'FLAT' if ph['flat'] else 'not flat'}; {ph['band_transitions_in_window']} in band "
            f"in {res['band_window_ms']:g} ms",
            transform=ax.transAxes,
            va="top",
            fontsize=8,
        )
        ax.legend(fontsize=7, loc="upper right")
    axes[0][0].set_ylabel(f"transitions in the last {res['histogram_window_ms']:g} ms")
    fig.suptitle(f"Δt histograms of a sudden start at {res['speed_m_s']:g} m/s (auto mode)")
    fig.tight_layout()
    return save_figure(fig, path)


def plot_measure(value: dict, res: dict, path: Path) -> Path:
    t, st = value["time_s"], value["stage"]
    n, measure = flatness(value["counts"])
    nb = band_window_counts(value)
    fig, axes = plt.subplots(3, 1, figsize=(9, 6.5), sharex=True)
    for ax in axes:
        shade_stages(ax, t, st, label=ax is axes[0])
        for ph in res["phases"]:
            ax.axvline(ph["time_s"], color="k", lw=0.8, ls="--")
    axes[0].plot(t, measure, "k-", lw=1)
    axes[0].axhline(res["peak_ratio"], color="r", ls=":", label=f"flat below {res['peak_ratio']:g}")
    axes[0].set_ylabel("peak·bins / n")
    axes[0].legend(fontsize=7, loc="upper right")
    axes[1].plot(t, n, "k-", lw=1)
    axes[1].axhline(res["min_count"], color="r", ls=":", label=f"flat below n = {res['min_count']}")
    axes[1].set_ylabel("n in histogram")
    axes[1].legend(fontsize=7, loc="upper right")
    axes[2].plot(t, nb, "g-", lw=1)
    axes[2].axhline(
        res["min_band_transitions"], color="r", ls=":", label=f"AVF lost below {res['min_band_transitions']}"
    )
    axes[2].set_ylabel(f"in band / {res['band_window_ms']:g} ms")
    axes[2].set_xlabel("sim time (s)")
    axes[2].legend(fontsize=7, loc="upper right")
    for ph in res["phases"]:
        axes[0].text(ph["time_s"], axes[0].get_ylim()[1] * 0.92, f" {ph['phase']}", fontsize=9)
    fig.suptitle("What declares the histogram flat, and the in-band count, over the run (stages shaded)")
    fig.tight_layout()
    return save_figure(fig, path)


def finish(value: dict, out_dir: Path, command: str) -> tuple[dict, str]:
    res = analyse(value)
    (out_dir / TRACE).parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(
        out_dir / TRACE,
        **{
            k: value[k]
            for k in ("time_s", "stage", "counts", "edges_us", "tau_b_us", "flat", "band_us", "n_band_packet")
        },
    )
    figs = {"hist": "fig8_dt_histograms.png", "measure": "fig8_flatness_over_time.png"}
    plot_histograms(value, res, out_dir / figs["hist"])
    plot_measure(value, res, out_dir / figs["measure"])
    res["figures"] = figs
    rows = [
        [
            f"{ph['phase']}) {ph['name']}",
            cell(ph["time_s"], 2),
            cell(ph["stage"], 0),
            cell(ph["n_in_range"], 0),
            cell(ph["flatness_measure"], 1),
            cell(ph["flat"]),
            cell(ph["tau_b_ms"], 1),
            cell(ph["tau1_ms"], 1),
            cell(ph["tau2_ms"], 1),
            cell(ph["band_transitions_in_window"], 0),
        ]
        for ph in res["phases"]
    ]
    md = [
        "## 2. Figure 8: the Δt histogram at the three phases",
        "",
        f"A sudden start at {res['speed_m_s']:g} m/s in `auto` mode, {res['duration_s']:g} simulated s; the "
        f"pipeline's rolling histogram ({res['bins']} log bins, last {res['histogram_window_ms']:g} ms). It is flat "
        f"when n < {res['min_count']} or peak·bins/n < {res['peak_ratio']:g}; the stage machine also counts the AVF "
        f"lost when fewer than {res['min_band_transitions']} transitions fall in the band in "
        f"{res['band_window_ms']:g} ms. Command: `{command}`.",
        "",
        f"![figure 8]({figs['hist']})",
        "",
        "*Figure 2.1 (paper's fig. 8) — the histogram at a) the packet that starts stage 2, b) mid-way while the arm "
        "follows the moving robot, c) when the AVF began to count as lost; band shaded, τ_b dashed, the red dots the "
        "peak height below which it is flat.* Command: `" + command + "`.",
        "",
        f"![flatness over time]({figs['measure']})",
        "",
        "*Figure 2.2 — the flatness measure, the histogram's count and the in-band count over the run, with their "
        "thresholds; phases a–c dashed.* Command: `" + command + "`.",
        "",
        "**Table 2.1 — the three phases** (stage switches: "
        + "; ".join(f"{sw['time_s']:.2f} s to stage {sw['to']} ({sw['reason']})" for sw in res["stage_switches"])
        + ").",
        "",
        md_table(
            [
                "phase",
                "time (s)",
                "stage",
                "n",
                "peak·bins/n",
                "flat",
                "τ_b (ms)",
                "τ1 (ms)",
                "τ2 (ms)",
                "in band per window",
            ],
            rows,
        ),
        "",
    ]
    return res, "\n".join(md)
