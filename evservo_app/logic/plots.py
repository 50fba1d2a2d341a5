"""Data for the two uPlot charts, built as plain numpy arrays (no GUI here).

uPlot (mode 1) takes one shared, sorted x array and one y array per series, all the
same length, as Float64 — there is no null, and custom path builders would need
JavaScript. So:

- the Δt histogram is a step line: each bin contributes its two edges at its count;
- τ1, τ2 and τ_b are vertical lines: each adds three samples at x = τ whose own series
  goes (below, top, below) while the histogram keeps its bin's count there; outside
  those samples a marker series sits below the visible range (``auto: False`` keeps it
  out of the y auto-range, and uPlot clips drawing to the plot area);
- the stages behind the error curve are filled series that are ``top`` inside their
  stage and 0 outside, with duplicated x at each switch so the shading has square edges.
"""

from __future__ import annotations

import collections

import numpy as np

MARKERS = (("τ1", "#e8590c"), ("τ2", "#1c7ed6"), ("τ_b", "#2f9e44"))
STAGE_FILL = {1: "rgba(250, 176, 5, 0.22)", 2: "rgba(64, 192, 87, 0.22)", 3: "rgba(76, 110, 245, 0.22)"}


def histogram_data(counts, edges_us, taus_us) -> tuple[np.ndarray, ...]:
    """(x in ms, histogram, τ1 line, τ2 line, τ_b line) for the Δt histogram chart.

    ``counts`` (B,), ``edges_us`` (B+1,) increasing; ``taus_us`` three values (µs) or
    None each. With no histogram yet, a flat zero line over 0.1 ms … 4 s is returned.
    """
    if counts is None or edges_us is None or len(edges_us) != len(counts) + 1 or len(counts) == 0:
        counts = np.zeros(1)
        edges_us = np.array([100.0, 4_000_000.0])
    counts = np.asarray(counts, dtype=float)
    edges = np.asarray(edges_us, dtype=float)
    x = np.repeat(edges, 2)[1:-1]  # e0 e1 e1 e2 e2 … eB
    h = np.repeat(counts, 2)
    top = 2.0 * max(float(counts.max()), 1.0) + 1.0
    below = -top
    lines = [np.full(x.shape, below) for _ in MARKERS]
    for m, tau in enumerate(taus_us):
        if tau is None or not np.isfinite(tau) or tau <= 0:
            continue
        tau = float(np.clip(tau, edges[0], edges[-1]))
        b = int(np.clip(np.searchsorted(edges, tau, side="right") - 1, 0, len(counts) - 1))
        at = int(np.searchsorted(x, tau, side="right"))
        x = np.insert(x, at, [tau, tau, tau])
        h = np.insert(h, at, [counts[b]] * 3)
        for j in range(len(lines)):
            lines[j] = np.insert(lines[j], at, [below, top, below] if j == m else [below, below, below])
    return (x / 1000.0, h, *lines)


def histogram_series() -> tuple[dict, ...]:
    """uPlot series for :func:`histogram_data`."""
    return (
        {"label": "Δt (ms)"},
        {"label": "transitions", "stroke": "#495057", "fill": "rgba(73, 80, 87, 0.25)", "width": 1.5},
        *({"label": name, "stroke": colour, "width": 2, "auto": False, "dash": (6, 4)} for name, colour in MARKERS),
    )


class ErrorHistory:
    """The last ``span_s`` seconds of (sim time, image error px, stage), sampled by the GUI."""

    def __init__(self, span_s: float = 30.0, max_samples: int = 2000, max_points: int = 400) -> None:
        self.span_s = span_s
        self.max_points = max_points
        self._rows: collections.deque = collections.deque(maxlen=max_samples)

    def add(self, t_s: float, error_px: float | None, stage: int | None) -> None:
        if self._rows and t_s < self._rows[-1][0]:
            self._rows.clear()  # the simulation was reset or a scenario loaded
        if self._rows and t_s == self._rows[-1][0]:
            return
        err = float(error_px) if error_px is not None and np.isfinite(error_px) else np.nan
        self._rows.append((float(t_s), err, int(stage) if stage is not None else 0))
        while self._rows and self._rows[-1][0] - self._rows[0][0] > self.span_s:
            self._rows.popleft()

    def __len__(self) -> int:
        return len(self._rows)

    def data(self) -> tuple[np.ndarray, ...]:
        """(t s, error px, stage 1 shade, stage 2 shade, stage 3 shade) for uPlot, at most
        about ``max_points`` samples (evenly picked) plus two per stage switch."""
        rows = np.array(self._rows, dtype=float).reshape(-1, 3)
        return error_data(rows[:, 0], rows[:, 1], rows[:, 2].astype(int), self.max_points)


def error_data(t, err, stage, max_points: int = 400) -> tuple[np.ndarray, ...]:
    """(t s, error px, stage 1 shade, stage 2 shade, stage 3 shade) for uPlot from samples ``t`` (s, sorted),
    ``err`` (px, NaN: none) and ``stage`` (1–3; 0 none): at most about ``max_points`` samples (evenly picked)
    plus two per stage switch."""
    t, err, stage = np.asarray(t, dtype=float), np.asarray(err, dtype=float), np.asarray(stage, dtype=int)
    if len(t) < 2:
        t = np.array([0.0, 1.0])
        return (t, np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(2))
    if len(t) > max_points:  # a chart is a few hundred pixels wide: send no more points
        keep = np.unique(np.linspace(0, len(t) - 1, max_points).round().astype(int))
        t, err, stage = t[keep], err[keep], stage[keep]
    finite = err[np.isfinite(err)]
    top = 1.05 * float(finite.max()) if finite.size and finite.max() > 0 else 1.0
    # Square edges: at every switch, repeat the time so the shading jumps, not ramps.
    switches = np.flatnonzero(stage[1:] != stage[:-1]) + 1
    t2 = np.insert(t, switches, t[switches])
    err2 = np.insert(err, switches, err[switches])
    stage_before = np.insert(stage, switches, stage[switches - 1])
    shades = [np.where(stage_before == k, top, 0.0) for k in (1, 2, 3)]
    # Gaps (no error available) are drawn as 0-height breaks; uPlot has no nulls here.
    err2 = np.where(np.isfinite(err2), err2, 0.0)
    return (t2, err2, *shades)


def error_series() -> tuple[dict, ...]:
    """uPlot series for :meth:`ErrorHistory.data`."""
    shade = (
        {"label": f"stage {k}", "stroke": "rgba(0,0,0,0)", "fill": STAGE_FILL[k], "width": 0, "points": {"show": False}}
        for k in (1, 2, 3)
    )
    return (
        {"label": "t (s)"},
        {"label": "error (px)", "stroke": "#c92a2a", "width": 2, "points": {"show": False}},
        *shade,
    )
