"""Plots of a sweep's table (``DIR/results.parquet``), as PNG through :func:`evservo.runs.figures.save_figure`.

Two views, over the runs that finished without error, averaged over every other key and the seeds:

- ``lines``: a figure (``--y``, e.g. ``max_error_px``) over one key (``--x``), one line per value of
  ``--color`` (e.g. ``mode``), the band between the lowest and the highest run;
- ``heatmap``: a figure (``--value``) over two keys (``--x``, ``--y``), each cell's mean written in it.

A boolean figure (``lost``) is averaged as the share of runs where it held. :func:`builtin_views`
writes the usual set for a sweep: each headline figure over each grid key, by mode when the grid
varies it, and heatmaps over the first two other keys.
"""

from __future__ import annotations

import json
import math
from collections import defaultdict
from pathlib import Path

import numpy as np

from .figures import save_figure
from .store import read_table

HEADLINE_FIGURES = ("max_error_px", "response_latency_s", "lost")
"""The summary figures the built-in views show (DVS px, s, share of runs lost)."""
VIEWS = ("lines", "heatmap")


def _number(v) -> float | None:
    if isinstance(v, bool):
        return float(v)
    if isinstance(v, (int, float)) and math.isfinite(v):
        return float(v)
    return None


def _check(rows: list[dict], *keys: str) -> None:
    columns = sorted({k for r in rows for k in r})
    for key in keys:
        if key not in columns:
            raise ValueError(f"{key!r} is not a column of the sweep's table; its columns are {columns}")


def _levels(rows: list[dict], key: str) -> list:
    """The values ``key`` takes, numerically sorted when they are all numbers, else in first-seen order."""
    seen = list(dict.fromkeys(r[key] for r in rows))
    return sorted(seen) if all(_number(v) is not None for v in seen) else seen


def _groups(rows: list[dict], by: tuple[str, ...], value: str) -> dict[tuple, list[float]]:
    out: dict[tuple, list[float]] = defaultdict(list)
    for r in rows:
        v = _number(r.get(value))
        if v is not None:
            out[tuple(r[k] for k in by)].append(v)
    return out


def _label(v) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


def plot_lines(rows: list[dict], x: str, y: str, color: str | None, path: Path) -> Path:
    """``y`` over ``x``, one line per value of ``color``: mean, and min–max band over the runs."""
    import matplotlib.pyplot as plt

    _check(rows, x, y, *([color] if color else []))
    xs = _levels(rows, x)
    numeric = all(_number(v) is not None for v in xs)
    pos = {v: (float(v) if numeric else i) for i, v in enumerate(xs)}
    groups = _groups(rows, (x, color) if color else (x,), y)
    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    n_max = 0
    for c in _levels(rows, color) if color else [None]:
        pts = [(pos[v], groups[(v, c) if color else (v,)]) for v in xs if groups.get((v, c) if color else (v,))]
        if not pts:
            continue
        px = np.array([p for p, _ in pts])
        vals = [np.asarray(g) for _, g in pts]
        n_max = max(n_max, *(len(g) for g in vals))
        line = ax.plot(px, [g.mean() for g in vals], "o-", label=None if c is None else f"{color} = {_label(c)}")[0]
        ax.fill_between(px, [g.min() for g in vals], [g.max() for g in vals], color=line.get_color(), alpha=0.18)
    if not numeric:
        ax.set_xticks(range(len(xs)), [_label(v) for v in xs])
    ax.set_xlabel(x)
    ax.set_ylabel(f"{y} (share of runs)" if y == "lost" else y)
    ax.set_title(f"{y} over {x}: mean of up to {n_max} runs per point, band from lowest to highest", fontsize=9)
    if color:
        ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return save_figure(fig, path)


def heatmap_cells(rows: list[dict], x: str, y: str, value: str) -> tuple[list, list, np.ndarray]:
    """``(x levels, y levels, means)``: the mean of ``value`` over the runs of each cell, shape
    (len(y levels), len(x levels)), NaN where no run has a number."""
    _check(rows, x, y, value)
    xs, ys = _levels(rows, x), _levels(rows, y)
    grid = np.full((len(ys), len(xs)), np.nan)
    for (vx, vy), vals in _groups(rows, (x, y), value).items():
        grid[ys.index(vy), xs.index(vx)] = np.mean(vals)
    return xs, ys, grid


def plot_heatmap(rows: list[dict], x: str, y: str, value: str, path: Path) -> Path:
    """The mean of ``value`` over the cells of ``x`` × ``y``, each cell's mean written in it."""
    import matplotlib.pyplot as plt

    xs, ys, grid = heatmap_cells(rows, x, y, value)
    fig, ax = plt.subplots(figsize=(1.2 * len(xs) + 3.0, 0.6 * len(ys) + 2.4))
    im = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis")
    for (i, j), v in np.ndenumerate(grid):
        if np.isfinite(v):
            ax.text(j, i, f"{v:.3g}", ha="center", va="center", fontsize=8, color="w")
    ax.set_xticks(range(len(xs)), [_label(v) for v in xs])
    ax.set_yticks(range(len(ys)), [_label(v) for v in ys])
    ax.set_xlabel(x)
    ax.set_ylabel(y)
    fig.colorbar(im, ax=ax, label=f"{value} (share of runs)" if value == "lost" else value)
    ax.set_title(f"mean {value} over {x} × {y} (every other key and seed pooled)", fontsize=9)
    fig.tight_layout()
    return save_figure(fig, path)


def _ok(rows: list[dict]) -> list[dict]:
    ok = [r for r in rows if r.get("status") == "ok"]
    if not ok:
        raise ValueError("the sweep's table has no run that finished without error; nothing to plot")
    return ok


def builtin_views(rows: list[dict], keys: list[str], out_dir: Path) -> list[Path]:
    """Each headline figure over each grid key (by mode when the grid varies it), and heatmaps of
    them over the first two other keys; ``keys`` are the grid's, in order."""
    rows = _ok(rows)
    color = "mode" if "mode" in keys else None
    others = [k for k in keys if k != "mode" and len(_levels(rows, k)) > 1]
    written = []
    for fig in HEADLINE_FIGURES:
        for x in others:
            name = f"lines-{fig}-over-{x}" + (f"-by-{color}" if color else "") + ".png"
            written.append(plot_lines(rows, x, fig, color, out_dir / name))
        if len(others) >= 2:
            written.append(plot_heatmap(rows, others[0], others[1], fig, out_dir / f"heatmap-{fig}.png"))
    return written


def plot_sweep(
    sweep_dir: Path | str,
    view: str | None = None,
    x: str | None = None,
    y: str | None = None,
    color: str | None = None,
    value: str | None = None,
    out: Path | str | None = None,
) -> list[Path]:
    """Plot the sweep in ``sweep_dir``: the built-in views (no ``view`` nor ``x``), or one view.
    PNGs go to ``out`` (a file for one view) or ``sweep_dir/plots/``."""
    sweep_dir = Path(sweep_dir)
    rows = read_table(sweep_dir)
    plots = sweep_dir / "plots"
    if view is None and x is None:
        manifest = sweep_dir / "sweep.json"
        keys = json.loads(manifest.read_text())["keys"] if manifest.is_file() else []
        written = builtin_views(rows, keys, Path(out) if out else plots)
        if not written:
            raise ValueError("the grid varies no key but mode (or nothing); give --x KEY --y FIGURE to plot")
        return written
    view = view or "lines"
    if view not in VIEWS:
        raise ValueError(f"--view must be one of {VIEWS}, got {view!r}")
    if x is None or y is None:
        raise ValueError(f"--view {view} needs --x KEY and --y {'FIGURE' if view == 'lines' else 'KEY'}")
    rows = _ok(rows)
    if view == "lines":
        path = Path(out) if out else plots / (f"lines-{y}-over-{x}" + (f"-by-{color}" if color else "") + ".png")
        return [plot_lines(rows, x, y, color, path)]
    value = value or "max_error_px"
    path = Path(out) if out else plots / f"heatmap-{value}-over-{x}-{y}.png"
    return [plot_heatmap(rows, x, y, value, path)]
