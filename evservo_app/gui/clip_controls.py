"""*Save clip* in the Timeline folder: the kept timeline (or its last N s) as an MP4 the tab downloads.

The frames are drawn by :mod:`evservo_app.logic.clip` from the timeline as it stands at the click; the 3D view
comes from viser's render of the tab that clicked (``client.get_render``): the app moves the scene to each
frame's step while the GUI thread holds still (``hold``), renders it, and puts it back. When no tab can
render, or the renders would take longer than :data:`~evservo_app.logic.clip.SCENE_BUDGET_S`, the clip is
the panels only and its caption and the notification say so. The work runs off viser's event loop (a
thread), so the page stays live; an error is one notification and the server runs on.
"""

from __future__ import annotations

import asyncio
import logging
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import viser

from evservo.io.video import Playback, write_mp4

from ..logic.clip import SCENE_SIZE, choose_scene, clip_frames, plan_frames
from ..logic.notify import Notify, guarded
from ..logic.runner import Published
from ..logic.timeline import SPAN_S, Timeline

log = logging.getLogger("evservo.app")

FPS_HZ = 30.0
"""Frames per second of video of a saved clip (Hz)."""
SIM_MS_CHOICES = ("5", "10", "20", "40")
"""Sim time between two frames (ms) the folder offers: at 30 fps, 0.15 × to 1.2 × sim time."""
RENDER_TIMEOUT_S = 10.0
"""Longest one render of the 3D view may take before the clip goes on without it (s)."""

ShowStep = Callable[[Published], None]
"""Moves the 3D view to a step (the app's scene update; the GUI thread is held meanwhile)."""


class ClipControls:
    """The clip's controls, built in the current container (the Timeline folder)."""

    def __init__(
        self,
        gui: viser.GuiApi,
        timeline: Timeline,
        notify: Notify,
        show_step: ShowStep | None = None,
        hold: threading.Event | None = None,
    ) -> None:
        self.timeline, self._notify, self.show_step = timeline, notify, show_step
        self.hold = hold or threading.Event()
        self.busy = threading.Lock()
        self.last_s = gui.add_number(
            "Clip: last (s)", SPAN_S, min=0.01, max=SPAN_S, step=0.01, hint="sim seconds of the timeline the clip shows"
        )
        self.sim_ms = gui.add_dropdown(
            "Clip: sim ms per frame",
            SIM_MS_CHOICES,
            initial_value="10",
            hint=f"sim time between two frames (ms), at {FPS_HZ:g} frames per second of video",
        )
        self.with_3d = gui.add_checkbox("Clip: with the 3D view", True, hint="rendered by this tab; slower")
        self.save = gui.add_button("Save clip", icon=viser.Icon.MOVIE, hint="an MP4 of the panels, time and markers")
        self.save.on_click(guarded(lambda c, t, b: self._notify(c, t, b), "save the clip", self._clicked))

    async def _clicked(self, client: viser.ClientHandle | None) -> None:
        if not self.busy.acquire(blocking=False):
            raise ValueError("a clip is being saved already; wait for its notification")
        try:
            name, data, summary = await asyncio.to_thread(self.make, client)
        finally:
            self.busy.release()
        if client is not None:
            client.send_file_download(name, data)
        self._notify(client, "Clip saved", summary)

    def make(self, client: viser.ClientHandle | None) -> tuple[str, bytes, str]:
        """Draw and encode the clip (any thread but viser's event loop); returns (file name, MP4 bytes, summary)."""
        playback = Playback(FPS_HZ, float(self.sim_ms.value))
        frames = plan_frames(self.timeline, playback, float(self.last_s.value))
        render = self._render(client) if self.with_3d.value else None
        self.hold.set()
        try:
            scene, note = choose_scene(render, frames, time.perf_counter)
            if render is None and not self.with_3d.value:
                note = "panels only (the 3D view was left out by choice)"
            t, err, _ = self.timeline.error_rows()
            images = clip_frames(frames, self.timeline.markers(), (t, err), scene, note)
            lo, hi = (float(f.entry.snapshot.sim_time_s) for f in (frames[0], frames[-1]))
            size: list[int] = []
            name = f"evservo-clip-{lo:.3f}-{hi:.3f}s.mp4"
            with tempfile.TemporaryDirectory(prefix="evservo-clip-") as tmp:
                path = Path(tmp) / name
                n = write_mp4(path, _sized(images, size), playback.fps_hz)
                data = path.read_bytes()
        finally:
            self.hold.clear()
        view = "with the 3D view" if scene is not None else note
        summary = (
            f"{name}: {n} frames, sim {lo:.4f} s … {hi:.4f} s, {playback.describe()}, "
            f"{size[1]} × {size[0]} px, {len(data) / 1e6:.1f} MB; {view}"
        )
        return name, data, summary

    def _render(self, client: viser.ClientHandle | None):
        if client is None or self.show_step is None:
            return None
        h, w = SCENE_SIZE

        def render(entry: Published) -> np.ndarray:
            self.show_step(entry)
            return client.get_render(h, w, timeout=RENDER_TIMEOUT_S)

        return render


def _sized(images, size: list):
    """Yield ``images``, noting the first one's (height, width) px in ``size`` (for the summary)."""
    for img in images:
        if not size:
            size.extend(img.shape[:2])
        yield img
