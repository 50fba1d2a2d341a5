"""The image and plot panels: GUI handles, updated from a :class:`evservo_app.view.View`.

All panels are server-wide handles, so every open tab shows the same pictures and a
tab that connects later gets the current ones. :meth:`Panels.update` is called by the
GUI thread only; the images are encoded once per update, whatever the number of tabs.
Plots are refreshed at a lower rate than images (``plot_every``), because a uPlot
update re-sends all its points.
"""

from __future__ import annotations

import numpy as np
import viser

from . import drawing, plots
from .view import View

EVENT_SCALE = 3  # 128 px sensor → 384 px panel
RGB_WIDTH = 384

LABEL_EVENTS = "DVS events (ON orange, OFF blue) · AVF · s_d · tracker clusters (violet)"
LABEL_CLUSTERS = "Transitions by class (fast red, band green, slow grey) · clusters"
LABEL_RGB = "Conventional camera · classical four points"
TITLE_HIST = "Δt histogram (ms, log) with τ1, τ2, τ_b"
TITLE_ERROR = "Image error (px) over time; stages shaded"


def render_events(view: View) -> np.ndarray:
    """The event image of the last window with the AVF and s_d drawn over it."""
    img = drawing.upscale(drawing.event_image(view.events, view.sensor_shape), EVENT_SCALE)
    drawing.draw_desired(img, view.s_d_px, EVENT_SCALE)
    drawing.draw_tracker_clusters(img, view.tracker_clusters, view.tracker_tracked_id, EVENT_SCALE)
    tracker = view.source == "tracker"
    points = view.tracker_px if tracker else view.avf_px
    colour = drawing.TRACKER_RGB if tracker else drawing.AVF_RGB
    drawing.draw_four_points(img, points, EVENT_SCALE, colour, axis=True, labels=True)
    n = 0 if view.events is None else len(view.events)
    drawing.caption(img, f"t = {view.sim_time_s:6.2f} s   {n} events")
    if points is None:
        drawing.caption(img, "no supported tracker cluster" if tracker else "no valid AVF", row=1)
    elif tracker and view.tracker_clusters is not None:
        drawing.caption(img, f"tracker: {len(view.tracker_clusters)} clusters, arrows = 0.1 s of motion", row=1)
    if view.s_d_px is None:
        drawing.caption(img, "s_d not captured yet", row=2)
    if view.lost:
        drawing.caption(img, "TARGET LOST from the active camera", row=3)
    return img


def render_clusters(view: View) -> np.ndarray:
    """Transitions coloured by class, with each cluster's centre and radius."""
    img = drawing.upscale(drawing.transitions_image(view.transitions, view.classes, view.sensor_shape), EVENT_SCALE)
    drawing.draw_clusters(
        img,
        view.cluster_centres_px,
        view.cluster_radii_px,
        view.cluster_classes,
        EVENT_SCALE,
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
        drawing.caption(img, "no frame yet (rendered when stage 3 may need it)")
        return img
    img, k = drawing.fit_width(np.asarray(view.rgb, dtype=np.uint8), RGB_WIDTH)
    drawing.draw_desired(img, view.sd_rgb_px, k)
    drawing.draw_four_points(img, view.classical_px, k, drawing.CLASSICAL_RGB, axis=True, labels=True)
    age = f"frame of t = {view.rgb_time_s:.2f} s" if view.rgb_time_s is not None else "frame"
    drawing.caption(img, age if view.classical_px is not None else f"{age}, no classical features")
    return img


class Panels:
    """Creates the panels in two GUI containers (the event camera's images in
    ``events_tab``; the conventional camera and the plots in ``frame_tab``) and refreshes them."""

    def __init__(self, gui: viser.GuiApi, events_tab, frame_tab, plot_every: int = 3) -> None:
        self._gui = gui
        self._plot_every = max(1, plot_every)
        self._n = 0
        self.errors = plots.ErrorHistory()
        empty = drawing.blank((128 * EVENT_SCALE, 128 * EVENT_SCALE))
        with events_tab:
            self.events = gui.add_image(empty, label=LABEL_EVENTS, format="png")
            self.clusters = gui.add_image(empty, label=LABEL_CLUSTERS, format="png")
        with frame_tab:
            self._add_frame_and_plots(gui)

    def _add_frame_and_plots(self, gui: viser.GuiApi) -> None:
        self.rgb = gui.add_image(
            drawing.blank((RGB_WIDTH * 3 // 4, RGB_WIDTH)), label=LABEL_RGB, format="jpeg", jpeg_quality=85
        )
        self.histogram = gui.add_uplot(
            plots.histogram_data(None, None, (None, None, None)),
            plots.histogram_series(),
            title=TITLE_HIST,
            scales={"x": {"time": False, "distr": 3, "log": 10}, "y": {"auto": True}},
            axes=({"label": "Δt (ms)"}, {"label": "count"}),
            legend={"show": True, "live": False},
            aspect=1.6,
        )
        self.error = gui.add_uplot(
            self.errors.data(),
            plots.error_series(),
            title=TITLE_ERROR,
            scales={"x": {"time": False, "auto": True}, "y": {"auto": True}},
            axes=({"label": "sim time (s)"}, {"label": "error (px)"}),
            legend={"show": True, "live": False},
            aspect=1.6,
        )

    def update(self, view: View) -> None:
        """Redraw the images (every call) and the plots (every ``plot_every``-th call)."""
        self._n += 1
        self.errors.add(view.sim_time_s, view.error_px, view.stage)
        self.events.image = render_events(view)
        self.clusters.image = render_clusters(view)
        self.rgb.image = render_rgb(view)
        if self._n % self._plot_every == 0:
            taus = (view.tau1_us, view.tau2_us, view.tau_b_us)
            self.histogram.data = plots.histogram_data(view.hist_counts, view.hist_edges_us, taus)
            self.error.data = self.errors.data()
