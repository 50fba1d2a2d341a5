"""A clip of the timeline (issue 21, item 4): each frame the panels at one sim time, side by side, under a
time label (0.1 ms) and the marker strip with the cursor at that time; :func:`write_clip` writes them as an MP4
(:func:`evservo.io.video.write_mp4`, atomic).

Frame ``k`` shows the timeline's step at or before ``start + k × sim_ms_per_frame`` (the
:class:`~evservo.io.video.Playback`); its label is that step's own sim time. A frame is, per arm (two rows
in a race, A above B): the event camera with its features, the transitions by class with the clusters, the
frame camera above the image error up to that time — the panels' own drawing (:mod:`.images`). When the
caller can render the 3D view (the app: viser's client render of a connected tab) it gives one image per
frame through ``scene``, drawn at the left; without it the frame says "panels only" and why.

No viser here: the app and a headless run (:func:`evservo_app.clip_run.record_clip`) share it.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from evservo.io.video import Playback, write_mp4

from . import drawing
from .images import render_clusters, render_events, render_rgb
from .markers import Marker, render_strip
from .runner import Published
from .timeline import Timeline
from .view import view_of

ROW_PX = 384
"""Height of one arm's row of panels (px; the DVS128 panels' 128 px × 3)."""
PANEL_W = 384
"""Width of each panel (px)."""
HEADER_PX = 40
"""Height of the time label's bar (px)."""
STRIP_PX = 44
"""Height of the marker strip (px; as the Timeline folder's)."""
SCENE_W = 512
"""Width the 3D view is drawn at (px; 4:3 of a row)."""
ERROR_MAX_PX = 60.0
"""Top of the error chart's axis (px of image error; larger errors are drawn at the top; an assumption)."""

SceneRender = Callable[[Published], np.ndarray]
"""The 3D view at a step: an RGB uint8 image of any size (the app: viser's ``client.get_render``)."""


@dataclass(frozen=True)
class ClipFrame:
    """One frame's content: ``t_s`` the sim time asked (s), ``entry`` the timeline's step at or before it."""

    t_s: float
    entry: Published


def plan_frames(timeline: Timeline, playback: Playback, last_s: float | None = None) -> list[ClipFrame]:
    """The frames of the kept timeline (``last_s``: only its last that many sim seconds), taken now: the
    entries are immutable records, so the clip is what the timeline held at this moment however it moves on."""
    span = timeline.span
    if span is None:
        raise ValueError("the timeline is empty: nothing has been stepped since the start or the last reset")
    lo, hi = span
    if last_s is not None:
        if not last_s > 0:
            raise ValueError(f"the clip's length must be > 0 s of sim time, got {last_s!r}")
        lo = max(lo, hi - float(last_s))
    return [ClipFrame(float(t), timeline.at(float(t))) for t in playback.frame_times_s(lo, hi)]


def _error_chart(t: np.ndarray, err: np.ndarray, t_lo: float, t_hi: float, size: tuple[int, int]) -> np.ndarray:
    """Image error (px) over sim time ``t_lo`` … ``t_hi`` (s) as a small RGB chart."""
    h, w = size
    img = np.full((h, w, 3), 250, np.uint8)
    x0, x1, y0, y1 = 34, w - 6, 18, h - 6
    cv2.rectangle(img, (x0, y0), (x1, y1), (225, 225, 230), 1)
    font, grey = cv2.FONT_HERSHEY_SIMPLEX, (70, 70, 70)
    cv2.putText(img, f"image error (px, 0-{ERROR_MAX_PX:g})", (x0, 13), font, 0.38, grey, 1, cv2.LINE_AA)
    ok = np.isfinite(err)
    if ok.sum() >= 2 and t_hi > t_lo:
        xs = x0 + (t[ok] - t_lo) / (t_hi - t_lo) * (x1 - x0)
        ys = y1 - np.clip(err[ok] / ERROR_MAX_PX, 0.0, 1.0) * (y1 - y0)
        pts = np.stack([xs, ys], axis=1).round().astype(np.int32)
        cv2.polylines(img, [pts], False, (200, 60, 40), 1, cv2.LINE_AA)
    return img


def _fit(img: np.ndarray, h: int, w: int) -> np.ndarray:
    """``img`` resized into an ``h`` × ``w`` box (aspect kept), centred on black."""
    img = np.ascontiguousarray(np.asarray(img, dtype=np.uint8)[..., :3])
    k = min(h / img.shape[0], w / img.shape[1])
    small = cv2.resize(
        img, (max(1, round(img.shape[1] * k)), max(1, round(img.shape[0] * k))), interpolation=cv2.INTER_AREA
    )
    out = np.zeros((h, w, 3), np.uint8)
    y, x = (h - small.shape[0]) // 2, (w - small.shape[1]) // 2
    out[y : y + small.shape[0], x : x + small.shape[1]] = small
    return out


def _arm_row(
    snap, window, settings, errors: tuple[np.ndarray, np.ndarray], t_lo: float, label: str | None
) -> np.ndarray:
    view = view_of(snap, window, settings)
    events, clusters = _fit(render_events(view), ROW_PX, PANEL_W), _fit(render_clusters(view), ROW_PX, PANEL_W)
    rgb_h = PANEL_W * 3 // 4
    t, err = errors
    chart = _error_chart(t, err, t_lo, float(view.sim_time_s), (ROW_PX - rgb_h, PANEL_W))
    right = np.vstack([_fit(render_rgb(view), rgb_h, PANEL_W), chart])
    if label:
        drawing.caption(events, label, row=4)
    return np.hstack([events, clusters, right])


def _rows(entry: Published, errors_a, errors_b, t_lo: float) -> np.ndarray:
    race = entry.race
    if race is None:
        return _arm_row(entry.snapshot, entry.window, entry.settings, errors_a, t_lo, None)
    labels = getattr(race, "labels", ("A", "B"))
    a = _arm_row(entry.snapshot, entry.window, race.a_settings, errors_a, t_lo, f"A: {labels[0]}")
    b = _arm_row(race.b_snapshot, race.b_window, race.b_settings, errors_b, t_lo, f"B: {labels[1]}")
    return np.vstack([a, b])


def _race_errors(entry: Published, col: int, t_s: float) -> tuple[np.ndarray, np.ndarray]:
    c = np.asarray(entry.race.curve, dtype=float).reshape(-1, 3)
    c = c[c[:, 0] <= t_s + 1e-9]
    return c[:, 0], c[:, col]


def compose_frame(
    frame: ClipFrame,
    span: tuple[float, float],
    markers: tuple[Marker, ...],
    errors: tuple[np.ndarray, np.ndarray],
    scene: np.ndarray | None = None,
    note: str = "",
) -> np.ndarray:
    """One frame of the clip (RGB uint8, even width and height): the time label, the panels (and the 3D view
    ``scene`` at the left when given), the marker strip over ``span`` (s) with the cursor at the frame's step.
    ``errors``: (t s, error px) of the kept steps (a single arm's; a race draws each arm's own curve)."""
    entry = frame.entry
    t_s = float(getattr(entry.snapshot, "sim_time_s", frame.t_s))
    t, err = errors
    keep = t <= t_s + 1e-9
    if entry.race is None:
        a_err, b_err = (t[keep], err[keep]), None
    else:
        a_err, b_err = _race_errors(entry, 1, t_s), _race_errors(entry, 2, t_s)
    body = _rows(entry, a_err, b_err, span[0])
    if scene is not None:
        body = np.hstack([_fit(scene, body.shape[0], SCENE_W), body])
    w = body.shape[1]
    header = np.full((HEADER_PX, w, 3), 30, np.uint8)
    font = cv2.FONT_HERSHEY_SIMPLEX
    cv2.putText(header, f"t = {t_s:.4f} s", (8, 28), font, 0.8, (255, 255, 255), 2, cv2.LINE_AA)
    text = f"{entry.scenario}" + (f"  |  {note}" if note else "")
    cv2.putText(header, text, (230, 26), font, 0.5, (210, 210, 210), 1, cv2.LINE_AA)
    strip = render_strip(span, markers, t_s, size=(STRIP_PX, w))
    out = np.vstack([header, body, strip])
    return out[: out.shape[0] // 2 * 2, : out.shape[1] // 2 * 2]


def clip_frames(
    frames: list[ClipFrame],
    markers: tuple[Marker, ...],
    errors: tuple[np.ndarray, np.ndarray],
    scene: SceneRender | None = None,
    note: str = "",
) -> Iterator[np.ndarray]:
    """The composed frames, one at a time (the strip spans the clip's own first to last step)."""
    if not frames:
        return
    span = (float(frames[0].entry.snapshot.sim_time_s), float(frames[-1].entry.snapshot.sim_time_s))
    inside = tuple(m for m in markers if span[0] - 1e-9 <= m.t_s <= span[1] + 1e-9)
    for f in frames:
        yield compose_frame(f, span, inside, errors, scene(f.entry) if scene is not None else None, note)


def write_clip(
    path: str | Path,
    timeline: Timeline,
    playback: Playback | None = None,
    last_s: float | None = None,
    scene: SceneRender | None = None,
    note: str = "",
) -> int:
    """Write the kept timeline (``last_s``: its last that many sim seconds) as an MP4 at ``playback``; returns
    the number of frames (``playback`` None: the default :class:`~evservo.io.video.Playback`). ``ValueError`` for
    an empty timeline or a place that cannot be written (nothing left)."""
    playback = playback or Playback()
    frames = plan_frames(timeline, playback, last_s)
    t, err, _stage = timeline.error_rows()
    return write_mp4(path, clip_frames(frames, timeline.markers(), (t, err), scene, note), playback.fps_hz)


SCENE_BUDGET_S = 60.0
"""Longest the 3D view may add to a clip (s of wall time for all its renders; above it the clip is panels only;
an assumption: a minute is as long as a person waits for a button)."""
SCENE_SIZE = (384, 512)
"""(height, width) px asked of the browser's render of the 3D view."""


def choose_scene(
    render: Callable[[Published], np.ndarray] | None,
    frames: list[ClipFrame],
    clock: Callable[[], float],
    budget_s: float = SCENE_BUDGET_S,
) -> tuple[SceneRender | None, str]:
    """Whether the clip can hold the 3D view: ``render`` (None: no tab to render it) is tried once on the first
    frame and timed with ``clock`` (s); the clip takes it when every frame's render fits ``budget_s``. Returns
    the per-frame render (or None) and the note the clip and the notification carry ("" with the 3D view)."""
    if render is None:
        return None, "panels only: no browser tab to render the 3D view"
    if not frames:
        return None, ""
    t0 = clock()
    try:
        first = render(frames[0].entry)
    except Exception as exc:  # a tab that closed, a render that timed out: the clip goes on without it
        return None, f"panels only: the 3D view could not be rendered ({type(exc).__name__}: {exc})"
    each = max(clock() - t0, 0.0)
    if each * len(frames) > budget_s:
        return None, (
            f"panels only: the 3D view takes {each:.2f} s a render, {each * len(frames):.0f} s for "
            f"{len(frames)} frames (over {budget_s:g} s)"
        )
    done = {id(frames[0].entry): first}
    return (lambda entry: done.pop(id(entry), None) if id(entry) in done else render(entry)), ""
