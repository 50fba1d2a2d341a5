"""PNG plots of a replay (matplotlib, Agg backend: no display needed).

- ``event_windows.png``: the filtered events of the windows with the most band transitions
  (ON − OFF count per pixel, red ON, blue OFF; image frame: x right, y down, px), the clusters
  live at each window's end (circles of radius r, coloured by class, labelled by id) and the
  window's last AVF (P1, P2, V1, V2 and its axis);
- ``dt_histogram.png``: Δt of every transition of the recording (log bins), the band [τ1, τ2] shaded;
- ``cluster_tracks.png``: events read and kept and band transitions per window, then the x and y
  of the live band clusters over time (sampled, one colour per id) with the AVF centre;
- ``tracker_track.png`` (when the event tracker ran): the kept events of the whole recording with
  the tracked centre's path over them (colour: time), then the raw events per window and the
  tracked centre's x and y over time (colour: tracked id).

Every PNG is written atomically (:func:`evservo.runs.figures.save_figure`).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..pipeline.classify import CLASS_NAMES  # noqa: E402
from .figures import save_figure as _save  # noqa: E402

CLASS_COLOURS = ("#ff8c00", "#00a000", "#808080")


def _seconds(t_us, t0_us) -> float:
    return (t_us - t0_us) * 1e-6


def plot_event_windows(result, path: Path) -> Path:
    """Grid of the kept windows' event images with clusters and AVF (see the module docstring)."""
    images = result.images
    t0 = result.windows[0]["t_start_us"] if result.windows else 0
    r_px = result.pipeline_config.cluster.r_px
    n = max(1, len(images))
    cols = min(3, n)
    rows = (n + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(3.6 * cols, 4.0 * rows + 0.6), squeeze=False, layout="constrained")
    for ax in axes.ravel():
        ax.set_axis_off()
    if not images:
        axes[0, 0].text(
            0.5, 0.5, "no window with band transitions", ha="center", va="center", transform=axes[0, 0].transAxes
        )
    for ax, im in zip(axes.ravel(), images):
        ax.set_axis_on()
        diff = im.counts[1].astype(np.int64) - im.counts[0]
        h, w = diff.shape
        ax.imshow(
            np.clip(diff, -3, 3),
            cmap="bwr_r",
            vmin=-3,
            vmax=3,
            interpolation="nearest",
            extent=(-0.5, w - 0.5, h - 0.5, -0.5),
        )
        for c in im.clusters:
            colour, band = CLASS_COLOURS[c["cls"]], c["cls"] == 1
            ax.add_patch(
                plt.Circle(
                    (c["x"], c["y"]), r_px, fill=False, color=colour, lw=1.6 if band else 0.7, ls="-" if band else "--"
                )
            )
            ax.text(c["x"], c["y"], str(c["id"]), color=colour, fontsize=7, ha="center", va="center")
        if im.avf is not None:
            p = np.asarray(im.avf["points_px"])
            ax.plot(p[:2, 0], p[:2, 1], "-", color="k", lw=1.5)
            ax.plot(p[2:, 0], p[2:, 1], ":", color="k", lw=1.2)
            for (x, y), name, marker in zip(p, ("P1", "P2", "V1", "V2"), ("o", "s", "^", "v")):
                ax.plot(x, y, marker, color="yellow", mec="k", ms=4, mew=0.6)
                ax.annotate(name, (x, y), xytext=(3, 3), textcoords="offset points", fontsize=6)
        t = _seconds(im.t_start_us, t0)
        ax.set_title(
            f"window {im.index}: {t:.1f}–{t + result.replay_config.window_us * 1e-6:.1f} s\n"
            f"{int(im.counts.sum())} kept ev, {im.band_transitions} band tr., "
            f"AVF {'yes' if im.avf else 'none'}",
            fontsize=8,
        )
        ax.set_xlim(-0.5, w - 0.5)
        ax.set_ylim(h - 0.5, -0.5)
        ax.tick_params(labelsize=7)
    handles = [plt.Line2D([], [], color=c, lw=1.5, label=f"{n} cluster") for c, n in zip(CLASS_COLOURS, CLASS_NAMES)]
    handles.append(plt.Line2D([], [], marker="o", color="yellow", mec="k", ls="", label="AVF"))
    fig.legend(handles=handles, loc="outside lower center", ncol=4, fontsize=8)
    fig.suptitle(
        "filtered events per window (red ON, blue OFF); clusters live at the window's end "
        "(solid: band, dashed: fast/slow); the window's last AVF",
        fontsize=9,
    )
    return _save(fig, path)


def plot_dt_histogram(result, path: Path) -> Path:
    """Δt histogram of all transitions with the band [τ1, τ2] shaded."""
    cls = result.pipeline_config.classify
    counts = result.dt_counts[1:-1]
    fig, ax = plt.subplots(figsize=(7.5, 3.6))
    ax.axvspan(
        cls.tau1_us,
        cls.tau2_us,
        color="#c8f0c8",
        label=f"band τ1={cls.tau1_us / 1000:g} ms … τ2={cls.tau2_us / 1000:g} ms",
    )
    ax.stairs(
        counts,
        result.dt_edges_us,
        fill=True,
        color="#3060a0",
        alpha=0.85,
        label=f"{int(result.dt_counts.sum())} transitions",
    )
    ax.set_xscale("log")
    ax.set_xlabel("transition time Δt (µs)")
    ax.set_ylabel("transitions per bin (10 per decade)")
    ax.set_title(
        f"Δt of all transitions · {Path(result.source['file']).name} · filter {result.pipeline_config.filter.kind}",
        fontsize=9,
    )
    ax.legend(fontsize=8)
    fig.tight_layout()
    return _save(fig, path)


def plot_cluster_tracks(result, path: Path) -> Path:
    """Activity per window, then band-cluster x(t), y(t) with the AVF centre."""
    wins = result.windows
    t0 = wins[0]["t_start_us"] if wins else 0
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True, gridspec_kw={"height_ratios": (1, 1.3, 1.3)})
    if wins:
        tw = np.array([_seconds(w["t_start_us"], t0) for w in wins])
        width = result.replay_config.window_us * 1e-6
        for key, colour, label in (
            ("events_read", "#bbbbbb", "events read"),
            ("events_kept", "#3060a0", "kept by the filter"),
        ):
            axes[0].bar(tw, [max(w[key], 0.5) for w in wins], width=width, align="edge", color=colour, label=label)
        axes[0].step(
            tw + width,
            [max(w["transitions"]["band"], 0.5) for w in wins],
            where="pre",
            color=CLASS_COLOURS[1],
            label="band transitions",
        )
        for w, t in zip(wins, tw):
            if w["avf_packets"]:
                for ax in axes[1:]:
                    ax.axvspan(t, t + width, color="#fff2b0", lw=0)
        axes[0].set_yscale("log")
        axes[0].legend(fontsize=7, loc="upper right")
    axes[0].set_ylabel("per window")
    tr = result.tracks
    avf = result.avf_track
    for ax, col, name in ((axes[1], 2, "x (column, px)"), (axes[2], 3, "y (row, px)")):
        if tr is not None and tr.size:
            ids = tr[:, 1].astype(np.int64)
            ax.scatter(
                _seconds(tr[:, 0], t0),
                tr[:, col],
                c=ids % 10,
                cmap="tab10",
                vmin=0,
                vmax=9,
                s=np.clip(tr[:, 4], 1, 40) * 0.5,
                lw=0,
            )
        if avf is not None and avf.size:
            ax.plot(_seconds(avf[:, 0], t0), avf[:, col - 1], "k.", ms=1.5, label="AVF centre M")
            ax.legend(fontsize=7, loc="upper right")
        ax.set_ylabel(name)
        size = result.source["sensor_size"][col - 2]
        ax.set_ylim((-0.5, size - 0.5) if col == 2 else (size - 0.5, -0.5))  # rows downwards, as in the image
    axes[1].set_title("live band clusters (colour: id, size: members); yellow: windows with an AVF", fontsize=9)
    axes[2].set_xlabel("time since the first event (s)")
    fig.tight_layout()
    return _save(fig, path)


def plot_tracker_track(result, path: Path) -> Path:
    """The event tracker's track over the recording (see the module docstring)."""
    wins = result.windows
    t0 = wins[0]["t_start_us"] if wins else 0
    tr = result.tracker_track
    fig = plt.figure(figsize=(11, 5.2), layout="constrained")
    grid = fig.add_gridspec(3, 2, width_ratios=(1, 1.5))
    ax_img = fig.add_subplot(grid[:, 0])
    ax_rate = fig.add_subplot(grid[0, 1])
    ax_x = fig.add_subplot(grid[1, 1], sharex=ax_rate)
    ax_y = fig.add_subplot(grid[2, 1], sharex=ax_rate)
    counts = result.event_counts
    h, w = counts.shape[1:]
    ax_img.imshow(
        np.log1p(counts.sum(axis=0)), cmap="Greys", interpolation="nearest", extent=(-0.5, w - 0.5, h - 0.5, -0.5)
    )
    if tr.size:
        path_pts = ax_img.scatter(tr[:, 1], tr[:, 2], c=_seconds(tr[:, 0], t0), cmap="viridis", s=2, lw=0)
        fig.colorbar(path_pts, ax=ax_img, shrink=0.7, label="time since the first event (s)")
    ax_img.set_xlim(-0.5, w - 0.5)
    ax_img.set_ylim(h - 0.5, -0.5)
    ax_img.set_title(f"kept events (log count) and the tracked centre · {tr.shape[0]} packet ends tracked", fontsize=8)
    if wins:
        tw = np.array([_seconds(x["t_start_us"], t0) for x in wins])
        width = result.replay_config.window_us * 1e-6
        ax_rate.bar(tw, [max(x["events_read"], 0.5) for x in wins], width=width, align="edge", color="#bbbbbb")
        ax_rate.set_yscale("log")
    ax_rate.set_ylabel("raw events\nper window", fontsize=8)
    for ax, col, name, size in ((ax_x, 1, "x (column, px)", w), (ax_y, 2, "y (row, px)", h)):
        if tr.size:
            ax.scatter(_seconds(tr[:, 0], t0), tr[:, col], c=tr[:, 5].astype(np.int64) % 10, cmap="tab10", s=2, lw=0)
        ax.set_ylabel(name, fontsize=8)
        ax.set_ylim((-0.5, size - 0.5) if col == 1 else (size - 0.5, -0.5))
    ax_rate.set_title("the event tracker's tracked centre over time (colour: tracked id)", fontsize=8)
    ax_y.set_xlabel("time since the first event (s)")
    return _save(fig, path)


def plot_replay(result, out_dir) -> list[Path]:
    """Write the PNGs of a replay into ``out_dir`` (three, and the tracker's when it ran); returns their paths."""
    out = Path(out_dir)
    written = [
        plot_event_windows(result, out / "event_windows.png"),
        plot_dt_histogram(result, out / "dt_histogram.png"),
        plot_cluster_tracks(result, out / "cluster_tracks.png"),
    ]
    if result.tracker_track is not None:
        written.append(plot_tracker_track(result, out / "tracker_track.png"))
    return written
