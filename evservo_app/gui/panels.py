"""The image and plot panels: GUI handles, updated from a :class:`evservo_app.logic.view.View` (the
images themselves are drawn by :mod:`evservo_app.logic.images`).

All panels are server-wide handles, so every open tab shows the same pictures and a
tab that connects later gets the current ones. :meth:`Panels.update` is called by the
GUI thread only; the images are encoded once per update, whatever the number of tabs, and only
when their pixels changed (:class:`ImageSlot`).
Plots are refreshed at a lower rate than images (``plot_every``), because a uPlot
update re-sends all its points.
"""

from __future__ import annotations

import numpy as np
import viser

from ..logic import drawing, plots
from ..logic.images import EVENT_SCALE, RGB_WIDTH, render_clusters, render_events, render_rgb
from ..logic.view import View

LABEL_EVENTS = "DVS events (ON orange, OFF blue) · AVF · s_d · tracker clusters (violet)"
LABEL_CLUSTERS = "Transitions by class (fast red, band green, slow grey) · clusters"
LABEL_RGB = "Conventional camera · classical four points"
TITLE_HIST = "Δt histogram (ms, log) with τ1, τ2, τ_b"
TITLE_ERROR = "Image error (px) over time; stages shaded"


class ImageSlot:
    """One image panel that is sent a new image only when its pixels differ from the last one sent: a
    panel that stands still (the frame camera before its first frame, every panel while paused) costs no
    encoding, no message and no decoding in the page. Comparing the pixels costs tens of µs; encoding and
    sending them, about a millisecond."""

    def __init__(self, handle) -> None:
        self.handle = handle
        self._last: np.ndarray | None = None
        self.sent = 0

    def show(self, image: np.ndarray) -> bool:
        """Send ``image`` unless it is the last one sent, pixel for pixel; whether it was sent."""
        last = self._last
        if last is not None and last.shape == image.shape and last.dtype == image.dtype and np.array_equal(last, image):
            return False
        self.handle.image = image
        self._last = image
        self.sent += 1
        return True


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
        self._slots = {name: ImageSlot(getattr(self, name)) for name in ("events", "clusters", "rgb")}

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

    def update(self, view: View, errors: tuple | None = None) -> None:
        """Redraw the images (every call) and the plots (every ``plot_every``-th call, and at once for a
        scrubbed step). ``errors``: the error chart's data (:func:`evservo_app.logic.plots.error_data`) of a
        time cursor off live, which then leaves the live history alone; None: the live history, sampled here."""
        self._n += 1
        if errors is None:
            self.errors.add(view.sim_time_s, view.error_px, view.stage)
        self._slots["events"].show(render_events(view))
        self._slots["clusters"].show(render_clusters(view))
        self._slots["rgb"].show(render_rgb(view))
        if errors is not None or self._n % self._plot_every == 0:
            taus = (view.tau1_us, view.tau2_us, view.tau_b_us)
            self.histogram.data = plots.histogram_data(view.hist_counts, view.hist_edges_us, taus)
            self.error.data = self.errors.data() if errors is None else errors
