"""The panels' images, drawn from a :class:`~evservo_app.logic.view.View` (arrays in, RGB uint8 out; no GUI):
the event camera with its features, the transitions by class with the clusters, the frame camera."""

from __future__ import annotations

import numpy as np

from . import drawing
from .view import View

EVENT_SCALE = 3  # 128 px sensor → 384 px panel
PANEL_PX = 384
"""The event panels' longest side (px) for the simulated DVS128 (its 128 px × ``EVENT_SCALE``)."""
RGB_WIDTH = 384


def event_scale(sensor_shape: tuple[int, int]) -> int:
    """Whole pixels per sensor pixel in the event panels: the sensor's longest side drawn about
    :data:`PANEL_PX` wide, never below 1 (a DVS128 3, a DAVIS240 2, a DAVIS346 or DVXplorer 640 × 480 1;
    the browser scales the image to the panel)."""
    return max(1, round(PANEL_PX / max(int(sensor_shape[0]), int(sensor_shape[1]))))


def render_events(view: View) -> np.ndarray:
    """The event image of the last window with the AVF and s_d drawn over it."""
    k = event_scale(view.sensor_shape)
    img = drawing.upscale(drawing.event_image(view.events, view.sensor_shape), k)
    drawing.draw_desired(img, view.s_d_px, k)
    drawing.draw_tracker_clusters(img, view.tracker_clusters, view.tracker_tracked_id, k)
    tracker = view.source == "tracker"
    points = view.tracker_px if tracker else view.avf_px
    colour = drawing.TRACKER_RGB if tracker else drawing.AVF_RGB
    drawing.draw_four_points(img, points, k, colour, axis=True, labels=True)
    n = 0 if view.events is None else len(view.events)
    drawing.caption(img, f"t = {view.sim_time_s:.4f} s   {n} events")
    if points is None:
        drawing.caption(img, "no supported tracker cluster" if tracker else "no valid AVF", row=1)
    elif tracker and view.tracker_clusters is not None:
        drawing.caption(img, f"tracker: {len(view.tracker_clusters)} clusters, arrows = 0.1 s of motion", row=1)
    if view.mode == "live":  # no robot attached: no s_d, no servo
        drawing.caption(img, "live camera: the arm is not driven", row=2)
    elif view.s_d_px is None:
        drawing.caption(img, "s_d not captured yet", row=2)
    if view.lost:
        drawing.caption(img, "TARGET LOST from the active camera", row=3)
    return img


def render_clusters(view: View) -> np.ndarray:
    """Transitions coloured by class, with each cluster's centre and radius."""
    k = event_scale(view.sensor_shape)
    img = drawing.upscale(drawing.transitions_image(view.transitions, view.classes, view.sensor_shape), k)
    drawing.draw_clusters(
        img,
        view.cluster_centres_px,
        view.cluster_radii_px,
        view.cluster_classes,
        k,
        tracked=view.tracked_cluster,
    )
    n_t = 0 if view.transitions is None else len(view.transitions)
    n_c = 0 if view.cluster_centres_px is None else len(view.cluster_centres_px)
    drawing.caption(img, f"{n_t} transitions   {n_c} clusters")
    return img


def render_rgb(view: View) -> np.ndarray:
    """The conventional camera's frame with the classical four points (stage 3's features)."""
    if view.rgb is None:
        img = drawing.blank((RGB_WIDTH * 3 // 4, RGB_WIDTH))
        if view.mode == "live":
            drawing.caption(img, "live camera: events only; no frame camera, the arm is not driven")
            drawing.caption(img, "(no robot is attached)", row=1)
        else:
            drawing.caption(img, "no frame yet (rendered when stage 3 may need it)")
        return img
    img, k = drawing.fit_width(np.asarray(view.rgb, dtype=np.uint8), RGB_WIDTH)
    drawing.draw_desired(img, view.sd_rgb_px, k)
    drawing.draw_four_points(img, view.classical_px, k, drawing.CLASSICAL_RGB, axis=True, labels=True)
    age = f"frame of t = {view.rgb_time_s:.4f} s" if view.rgb_time_s is not None else "frame"
    drawing.caption(img, age if view.classical_px is not None else f"{age}, no classical features")
    return img
