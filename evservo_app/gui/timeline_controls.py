"""The Timeline folder: a cursor over the last 10 s, steps of 1 and 10 ms, the markers, Live; and, while
a recording replays, its seek slider and playback speed.

The state lives in plain logic (:class:`~evservo_app.logic.timeline.Timeline`, fed by the runner's
published records; :class:`~evservo_app.logic.timeline.Cursor`); this module only turns clicks into
cursor moves and runner commands, and shows the cursor's time to 0.1 ms. A value the app writes into
its own slider comes back as an update without a client and is ignored: only the page's moves count.

- Moving the cursor detaches it from live: the panels, the race columns, the status line and the 3D
  view show the step at the cursor; the simulation keeps its own play state (Pause holds it; while it
  runs, the oldest steps leave the timeline and a cursor on them moves with the oldest kept).
- −10 ms … +10 ms move to the step at or before the new time, and always by at least one step; past the
  newest step the cursor is live again, and when the simulation is paused the step buttons step it
  (+1 ms: one 1 ms step of the loop).
- Live, Play and Step return the cursor to the running simulation.
- *Save clip* writes the kept timeline (or its last N s) as an MP4 the tab downloads (:mod:`.clip_controls`).
- A recording gets *Seek (s)* over its whole time and *Playback speed (×)*
  (:data:`~evservo_app.logic.runner.REPLAY_TIME_SCALE_RANGE`); a bad value is a notification naming the
  range and the control goes back to the value in force.
"""

from __future__ import annotations

import logging
import math
from typing import TYPE_CHECKING

import viser

from ..logic.markers import LEGEND, MARKER_GLYPH, Marker, render_strip
from ..logic.notify import Notify, guarded
from ..logic.replay_source import ReplaySnapshot
from ..logic.runner import REPLAY_TIME_SCALE_RANGE, Published, SimRunner
from ..logic.timeline import Cursor, Timeline
from .clip_controls import ClipControls
from .steady_text import add_steady_markdown

if TYPE_CHECKING:
    from .controls import Controls

log = logging.getLogger("evservo.app")

STEPS_MS = ("−10 ms", "−1 ms", "+1 ms", "+10 ms")
STEP_S = {"−10 ms": -0.010, "−1 ms": -0.001, "+1 ms": 0.001, "+10 ms": 0.010}
NO_MARKER = "jump to a marker …"
TIME_STEP_S = 0.0001
"""The cursor slider's resolution (s): 0.1 ms, the time shown."""
LIVE_EVERY = 5
"""While live and playing, the folder is refreshed every this many GUI updates (5 Hz at 25 Hz): the cursor
then only follows the run, and each refresh sends the slider, the text and the strip to every tab."""


def marker_option(m: Marker) -> str:
    """A marker as the dropdown lists it: its glyph, time (s, 0.1 ms) and label."""
    return f"{MARKER_GLYPH[m.kind]} {m.t_s:.4f} s · {m.label}"


def cursor_text(cursor: Cursor, latest: Published, kept: tuple[float, float] | None, kept_mb: float) -> str:
    """The folder's first lines: live or the cursor's time (0.1 ms), the kept span and its memory."""
    now = float(getattr(latest.snapshot, "sim_time_s", 0.0))
    state = "playing" if latest.playing else "paused"
    if cursor.live:
        head = f"**Live** · t = {now:.4f} s ({state})"
    else:
        head = f"**Cursor t = {cursor.t_s:.4f} s** · the run is at {now:.4f} s ({state}) · *Live* returns"
    span = "nothing kept yet" if kept is None else f"kept {kept[0]:.4f} s … {kept[1]:.4f} s"
    return f"{head}  \n{span} (the last 10 s of sim time, every step) · ≈ {kept_mb:.0f} MB"


class TimelineControls:
    """Builds the Timeline folder (and the recording's seek and speed) in the current container."""

    def __init__(
        self,
        gui: viser.GuiApi,
        runner: SimRunner,
        timeline: Timeline,
        cursor: Cursor,
        notify: Notify,
    ) -> None:
        self._runner, self.timeline, self.cursor, self._notify = runner, timeline, cursor, notify
        self._n = 0
        self._markers: tuple[Marker, ...] = ()
        self._strip_key: tuple | None = None
        self._state: tuple[bool, bool] | None = None  # (live, replaying) at the last refresh
        with gui.add_folder("Timeline"):
            self.text = add_steady_markdown(gui, "**Live**")
            self.strip = gui.add_image(render_strip(None, (), None), label="Timeline · markers", format="png")
            self.slider = gui.add_slider(
                "Cursor t (s)",
                0.0,
                1.0,
                TIME_STEP_S,
                0.0,
                hint="sim time of the step the panels and the 3D view show (0.1 ms); moving it leaves Live",
            )
            self.steps = gui.add_button_group("Step the cursor", STEPS_MS)
            self.live = gui.add_button("Live", icon=viser.Icon.PLAYER_SKIP_FORWARD, disabled=True)
            self.jump = gui.add_dropdown("Jump to marker", (NO_MARKER,), initial_value=NO_MARKER)
            self.clip = ClipControls(gui, timeline, notify)
            with gui.add_folder("Legend: markers and symbols", expand_by_default=False):
                self.legend = gui.add_markdown(LEGEND)
        with gui.add_folder("Recording", visible=False) as self.recording:
            self.seek = gui.add_slider(
                "Seek (s)", 0.0, 1.0, 0.005, 0.0, hint="time in the recording (s from its first event)"
            )
            lo, hi = REPLAY_TIME_SCALE_RANGE
            self.speed = gui.add_slider(
                "Playback speed (×)",
                lo,
                hi,
                0.05,
                1.0,
                hint=f"× real time, {lo:g}–{hi:g} (the status line shows the pace reached)",
            )
        g = lambda what, fn: guarded(lambda c, t, b: self._notify(c, t, b), what, fn)  # noqa: E731
        self.slider.on_update(self._from_page(g("move the time cursor", self._slider_moved)))
        self.steps.on_click(g("step the time cursor", lambda c: self.step(STEP_S[self.steps.value], c)))
        self.live.on_click(g("return to live", lambda c: self.go_live()))
        self.jump.on_update(self._from_page(g("jump to the marker", self._jump)))
        self.seek.on_update(self._from_page(g("seek in the recording", self._seek)))
        self.speed.on_update(self._from_page(g("set the playback speed", self._speed)))

    def follow(self, controls: Controls) -> None:
        """Play and Step (the Run folder's) show the running simulation again: the cursor goes live."""
        controls.play.on_click(lambda event: self.go_live())
        controls.step.on_click(lambda event: self.go_live())

    @staticmethod
    def _from_page(callback):
        """Run ``callback`` only for a value the page sent (the app's own writes come without a client)."""

        async def run(event: viser.GuiEvent) -> None:
            if event.client is not None:
                await callback(event)

        return run

    # ------------------------------------------------------------- behaviour
    def go_live(self) -> None:
        self.cursor.go_live()

    def seek_cursor(self, t_s: object, client: viser.ClientHandle | None = None) -> float:
        """Put the cursor at ``t_s`` (s; a ``ValueError`` naming the kept span outside it)."""
        return self.cursor.seek(t_s)

    def step(self, delta_s: float, client: viser.ClientHandle | None = None) -> None:
        """Move the cursor by ``delta_s``; past the newest step with the simulation paused, step it."""
        moved = self.cursor.step(delta_s)
        if moved is None and delta_s > 0 and not self._runner.published.playing:
            dt = self._runner.dt_s or 0.001
            for _ in range(max(1, round(delta_s / dt))):
                self._runner.step_once()

    def _slider_moved(self, client: viser.ClientHandle | None) -> None:
        try:
            self.seek_cursor(self.slider.value, client)
        except ValueError:
            self._show_slider()
            raise

    def _jump(self, client: viser.ClientHandle | None) -> None:
        choice = self.jump.value
        if choice == NO_MARKER:
            return
        found = next((m for m in self._markers if marker_option(m) == choice), None)
        self.jump.value = NO_MARKER
        if found is None:
            raise ValueError(f"{choice!r} is no longer on the timeline (it keeps the last 10 s)")
        self.seek_cursor(found.t_s, client)

    def _seek(self, client: viser.ClientHandle | None) -> None:
        value = self.seek.value
        self.cursor.go_live()
        self._runner.submit(f"seek the recording to {value!r} s", lambda loop: _seek_loop(loop, value), client)

    def _speed(self, client: viser.ClientHandle | None) -> None:
        try:
            self._runner.set_time_scale(self.speed.value, client)
        except ValueError:
            self.speed.value = self._runner.time_scale
            raise

    # ---------------------------------------------------------------- display
    def update(self, latest: Published) -> None:
        """Refresh the folder from the runner's newest record (GUI thread)."""
        self._n += 1
        state = (self.cursor.live, isinstance(latest.snapshot, ReplaySnapshot))
        following = self.cursor.live and latest.playing and state == self._state  # only the run's time moves
        self._state = state
        if following and self._n % LIVE_EVERY != 0:
            return
        span = self.timeline.span
        self.text.content = cursor_text(self.cursor, latest, span, self.timeline.bytes_kept / 1e6)
        if self.live.disabled != self.cursor.live:
            self.live.disabled = self.cursor.live
        markers = self.timeline.markers()
        if markers != self._markers:
            self._markers = markers
            self.jump.options = (NO_MARKER, *(marker_option(m) for m in markers))
        self._show_slider(span)
        cursor_s = self.cursor.t_s if not self.cursor.live else (span[1] if span else None)
        key = (span, markers, cursor_s)
        if key != self._strip_key:
            self._strip_key = key
            self.strip.image = render_strip(span, markers, cursor_s)
        self._show_recording(latest)

    def _show_slider(self, span: tuple[float, float] | None = None) -> None:
        span = span if span is not None else self.timeline.span
        if span is None:
            return
        lo, hi = (math.floor(span[0] / TIME_STEP_S) * TIME_STEP_S, math.ceil(span[1] / TIME_STEP_S) * TIME_STEP_S)
        hi = max(hi, lo + TIME_STEP_S)
        value = span[1] if self.cursor.live else float(self.cursor.t_s)
        if self.cursor.live or not lo <= self.slider.value <= hi:
            self.slider.min, self.slider.max = lo, hi
        if abs(self.slider.value - value) > TIME_STEP_S / 2:
            self.slider.value = min(max(round(value, 4), self.slider.min), self.slider.max)

    def _show_recording(self, latest: Published) -> None:
        snap = latest.snapshot
        replaying = isinstance(snap, ReplaySnapshot)
        if self.recording.visible != replaying:
            self.recording.visible = replaying
        if not replaying:
            return
        end = float(snap.replay_duration_s)
        if self.seek.max != max(end, 0.005):
            self.seek.max = max(end, 0.005)
        t = min(float(snap.sim_time_s), self.seek.max)
        if abs(self.seek.value - t) > 0.0025:
            self.seek.value = t
        if abs(self.speed.value - latest.time_scale) > 1e-9:
            self.speed.value = latest.time_scale


def _seek_loop(loop, t_s: float) -> None:
    seek = getattr(loop, "seek", None)
    if seek is None:
        raise ValueError("only a replayed recording can seek; scrub the timeline's cursor instead")
    seek(t_s)
