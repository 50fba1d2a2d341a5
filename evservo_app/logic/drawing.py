"""Pure image rendering for the panels: arrays in, RGB uint8 images out.

Event-camera images are drawn at the sensor's resolution and scaled up by an integer
factor with nearest-neighbour interpolation, so one sensor pixel stays one crisp
square; overlays (points, axes, circles) are then drawn at the display resolution with
sub-pixel accuracy. A sensor pixel (x, y) — column, row, origin at the top-left pixel's
centre — maps to the display point ``((x + 0.5)·k − 0.5, (y + 0.5)·k − 0.5)``.
"""

from __future__ import annotations

import cv2
import numpy as np

BACKGROUND = (28, 28, 32)
ON_RGB = (255, 110, 60)  # ON events: orange
OFF_RGB = (70, 160, 255)  # OFF events: blue
CLASS_RGB = {0: (255, 70, 70), 1: (70, 230, 110), 2: (150, 150, 170)}  # fast, band, slow
AVF_RGB = (255, 240, 80)
VIRTUAL_RGB = (255, 255, 255)
SD_RGB = (80, 255, 200)
CLASSICAL_RGB = (255, 40, 200)
TRACKER_RGB = (200, 130, 255)  # supported tracker clusters and the tracker's four points: violet
TRACKER_WEAK_RGB = (120, 130, 140)  # clusters below the support threshold: grey
ARROW_S = 0.1
"""A tracker cluster's velocity arrow shows this much motion (s): its length is |v| × 0.1 s."""
_SHIFT = 4  # cv2 fixed-point bits: coordinates × 16


def _fx(p: np.ndarray, k: float) -> tuple[int, int]:
    """Sensor pixel → cv2 fixed-point display coordinates."""
    return (int(round(((p[0] + 0.5) * k - 0.5) * (1 << _SHIFT))), int(round(((p[1] + 0.5) * k - 0.5) * (1 << _SHIFT))))


_BLANKS: dict[tuple[int, int], np.ndarray] = {}


def blank(shape: tuple[int, int]) -> np.ndarray:
    """A (height, width, 3) image of the background colour (a fresh copy)."""
    if shape not in _BLANKS:
        img = np.empty(shape + (3,), dtype=np.uint8)
        img[:] = BACKGROUND
        _BLANKS[shape] = img
    return _BLANKS[shape].copy()


def upscale(img: np.ndarray, k: int) -> np.ndarray:
    """Nearest-neighbour integer upscaling (one sensor pixel → a k×k square).

    cv2.resize with INTER_NEAREST at an integer factor maps output pixel i to input
    pixel floor(i / k), exactly like ``repeat``; it runs in C without the GIL."""
    if k == 1:
        return img.copy()
    return cv2.resize(img, (img.shape[1] * k, img.shape[0] * k), interpolation=cv2.INTER_NEAREST)


def _inside(x: np.ndarray, y: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    return (x >= 0) & (x < shape[1]) & (y >= 0) & (y < shape[0])


def event_image(events: np.ndarray | None, shape: tuple[int, int]) -> np.ndarray:
    """ON and OFF events of a window in two colours; where a pixel fired both, the later one shows."""
    img = blank(shape)
    if events is None or len(events) == 0:
        return img
    x = events["x"].astype(np.intp)
    y = events["y"].astype(np.intp)
    keep = _inside(x, y, shape)
    x, y, on = x[keep], y[keep], events["p"][keep] == 1
    colours = np.where(on[:, None], np.array(ON_RGB, np.uint8), np.array(OFF_RGB, np.uint8))
    # Assign in time order; numpy keeps the last of repeated indices in a simple assignment.
    img[y, x] = colours
    return img


def transitions_image(transitions: np.ndarray | None, classes: np.ndarray | None, shape: tuple[int, int]) -> np.ndarray:
    """Transitions coloured by speed class (fast red, band green, slow grey)."""
    img = blank(shape)
    if transitions is None or classes is None or len(transitions) == 0:
        return img
    x = np.asarray(transitions["x"]).astype(np.intp)
    y = np.asarray(transitions["y"]).astype(np.intp)
    c = np.asarray(classes).astype(np.intp)
    if c.shape != x.shape:
        return img
    keep = _inside(x, y, shape) & (c >= 0) & (c <= 2)
    palette = np.array([CLASS_RGB[0], CLASS_RGB[1], CLASS_RGB[2]], dtype=np.uint8)
    # Paint slow first and fast last so that the rarer, more telling classes stay visible.
    order = np.argsort(-c[keep], kind="stable")
    img[y[keep][order], x[keep][order]] = palette[c[keep][order]]
    return img


def draw_clusters(img: np.ndarray, centres, radii, classes, k: int, tracked: int | None = None) -> np.ndarray:
    """Circle of radius r (sensor px) and a cross at each cluster centre, in its class colour;
    the tracked cluster (index ``tracked``) gets a thick white circle."""
    if centres is None:
        return img
    for i, centre in enumerate(np.asarray(centres, dtype=float).reshape(-1, 2)):
        cls = int(classes[i]) if classes is not None and i < len(classes) else 1
        colour = CLASS_RGB.get(cls, (255, 255, 255))
        c = _fx(centre, k)
        if radii is not None and i < len(radii) and np.isfinite(radii[i]):
            rad = int(round(float(radii[i]) * k * (1 << _SHIFT)))
            if i == tracked:
                cv2.circle(img, c, rad, (255, 255, 255), 3, cv2.LINE_AA, _SHIFT)
            cv2.circle(img, c, rad, colour, 1, cv2.LINE_AA, _SHIFT)
        arm = 4 * k * (1 << _SHIFT) // 3
        cv2.line(img, (c[0] - arm, c[1]), (c[0] + arm, c[1]), colour, 2, cv2.LINE_AA, _SHIFT)
        cv2.line(img, (c[0], c[1] - arm), (c[0], c[1] + arm), colour, 2, cv2.LINE_AA, _SHIFT)
    return img


def draw_tracker_clusters(img: np.ndarray, clusters, tracked_id: int, k: float, arrow_s: float = ARROW_S) -> np.ndarray:
    """Each tracker cluster (:data:`evservo.pipeline.tracker.TRACKER_CLUSTER_DTYPE`) as its ellipse
    (half-extents along and across its major axis), a dot at its centre and its velocity as an arrow
    of ``arrow_s`` seconds of motion; supported ones green, the others grey, the tracked one thick."""
    if clusters is None or len(clusters) == 0:
        return img
    one = 1 << _SHIFT
    for c in clusters:
        if not (np.isfinite(c["x"]) and np.isfinite(c["y"])):
            continue
        colour = TRACKER_RGB if c["supported"] else TRACKER_WEAK_RGB
        thick = 3 if int(c["id"]) == tracked_id else 1
        centre = _fx(np.array([c["x"], c["y"]]), k)
        axes = tuple(
            int(round(max(0.5, float(r)) * k * one)) if np.isfinite(r) else one
            for r in (c["half_length_px"], c["half_width_px"])
        )
        angle = float(np.degrees(c["orientation_rad"])) if np.isfinite(c["orientation_rad"]) else 0.0
        cv2.ellipse(img, centre, axes, angle, 0.0, 360.0, colour, thick, cv2.LINE_AA, _SHIFT)
        cv2.circle(img, centre, 3 * one, colour, -1, cv2.LINE_AA, _SHIFT)
        v = np.array([c["vx"], c["vy"]], dtype=float)
        if np.all(np.isfinite(v)) and np.hypot(*v) * arrow_s * k >= 2.0:
            tip = _fx(np.array([c["x"], c["y"]]) + v * arrow_s, k)
            cv2.arrowedLine(img, centre, tip, colour, 2, cv2.LINE_AA, _SHIFT, 0.25)
    return img


def draw_frame(img: np.ndarray, colour, width: int = 5) -> np.ndarray:
    """A coloured border ``width`` px wide (tells the race's arms apart)."""
    img[:width], img[-width:], img[:, :width], img[:, -width:] = colour, colour, colour, colour
    return img


def draw_four_points(img: np.ndarray, pts, k: float, colour, *, axis: bool, labels: bool) -> np.ndarray:
    """Four feature points (P1, P2 filled; the two virtual points hollow), the major axis
    P1–P2 and the perpendicular through the virtual points when ``axis``."""
    if pts is None:
        return img
    pts = np.asarray(pts, dtype=float).reshape(4, 2)
    q = [_fx(p, k) for p in pts]
    if axis:
        cv2.line(img, q[0], q[1], colour, 2, cv2.LINE_AA, _SHIFT)
        cv2.line(img, q[2], q[3], colour, 1, cv2.LINE_AA, _SHIFT)
    rad = int(3.5 * max(k, 1) / 1.5 * (1 << _SHIFT))
    for i, p in enumerate(q):
        cv2.circle(img, p, rad, colour, -1 if i < 2 else 2, cv2.LINE_AA, _SHIFT)
        if labels:
            org = (p[0] // (1 << _SHIFT) + 6, p[1] // (1 << _SHIFT) - 6)
            cv2.putText(img, ("P1", "P2", "V1", "V2")[i], org, cv2.FONT_HERSHEY_SIMPLEX, 0.45, colour, 1, cv2.LINE_AA)
    return img


def draw_desired(img: np.ndarray, s_d_px, k: float) -> np.ndarray:
    """s_d as crosses joined into a quadrilateral (P1, V1, P2, V2 order)."""
    if s_d_px is None:
        return img
    pts = np.asarray(s_d_px, dtype=float).reshape(4, 2)
    q = [_fx(p, k) for p in pts]
    ring = [q[0], q[2], q[1], q[3]]
    cv2.polylines(img, [np.array(ring, np.int32)], True, SD_RGB, 1, cv2.LINE_AA, _SHIFT)
    arm = int(5 * max(k, 1) / 1.5 * (1 << _SHIFT))
    for p in q:
        cv2.line(img, (p[0] - arm, p[1] - arm), (p[0] + arm, p[1] + arm), SD_RGB, 2, cv2.LINE_AA, _SHIFT)
        cv2.line(img, (p[0] - arm, p[1] + arm), (p[0] + arm, p[1] - arm), SD_RGB, 2, cv2.LINE_AA, _SHIFT)
    return img


def caption(img: np.ndarray, text: str, *, row: int = 0) -> np.ndarray:
    """A line of small text at the top-left (row 0) or below it, with a dark backing."""
    y = 16 + 16 * row
    (w, h), _ = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, 0.42, 1)
    cv2.rectangle(img, (2, y - h - 4), (8 + w, y + 4), (0, 0, 0), -1)
    cv2.putText(img, text, (5, y), cv2.FONT_HERSHEY_SIMPLEX, 0.42, (235, 235, 235), 1, cv2.LINE_AA)
    return img


def fit_width(img: np.ndarray, width: int) -> tuple[np.ndarray, float]:
    """Resize an RGB frame to ``width`` columns (aspect kept); returns it and the scale."""
    if img.shape[1] == width:
        return np.ascontiguousarray(img[..., :3]).copy(), 1.0
    k = width / img.shape[1]
    out = cv2.resize(
        np.ascontiguousarray(img[..., :3]), (width, int(round(img.shape[0] * k))), interpolation=cv2.INTER_AREA
    )
    return out, k
