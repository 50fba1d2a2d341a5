"""GUI controls → settings and commands for the sim thread.

Callbacks do no numerics: each one validates the new value (:mod:`evservo_app.logic.settings_map`),
builds the new settings and hands them to the runner (applied at the next step), or
queues a command (play, force a stage, capture s_d …) that the sim thread runs between
steps. Bad input shows a notification in the tab that sent it, puts the control back
to the value in force, and changes nothing else.

No echo: the app writes a control only when the value in force changed from elsewhere (a preset, a
scenario load, Defaults, a rebuild; the band stage 1 placed while 'Band follows τ_b' is on), through
:class:`~evservo_app.gui.writes.Writes`; a value a control just sent is never written back into it.

Callbacks are ``async``: viser runs them one after the other on its event loop, in
the order the page sent them, so a fast slider drag cannot be applied out of order.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Awaitable, Callable
from typing import TYPE_CHECKING

import viser

from evservo.pipeline.config import FILTER_KINDS

from ..logic import settings_map as sm
from ..logic.notify import Notify, guarded
from ..logic.runner import TIME_SCALE_RANGE, SimRunner
from ..logic.scenarios import default_settings, scenario_robot_top
from .band_controls import BandControls
from .writes import Writes

if TYPE_CHECKING:
    from evservo.loop import LoopSettings

log = logging.getLogger("evservo.app")

MODE_LABELS = {"auto": "auto (events → classical)", "events": "events only", "classical": "classical only"}
MODE_BY_LABEL = {v: k for k, v in MODE_LABELS.items()}


class Controls:
    """Builds the controls in the current GUI container and wires them to ``runner``."""

    def __init__(
        self,
        gui: viser.GuiApi,
        runner: SimRunner,
        settings: LoopSettings,
        scenarios: tuple[str, ...],
        scenario: str,
        notify: Notify,
        has_sd: Callable[[int], bool],
        defaults: Callable[[str], LoopSettings] = default_settings,
        robot_top: Callable[[str], str] = scenario_robot_top,
    ) -> None:
        self._runner = runner
        self._notify = notify
        self._has_sd = has_sd
        self._defaults = defaults
        self._robot_top = robot_top
        self.lock = threading.RLock()  # re-entrant: a write may run a synchronous callback that takes it
        self.writes = Writes()
        self.settings = settings
        self.handles: dict[str, viser.GuiSliderHandle[float]] = {}
        self.scenario_in_force = scenario

        with gui.add_folder("Run"):
            self.play = gui.add_button("Play", icon=viser.Icon.PLAYER_PLAY)
            self.pause = gui.add_button("Pause", icon=viser.Icon.PLAYER_PAUSE)
            self.step = gui.add_button("Step", icon=viser.Icon.PLAYER_TRACK_NEXT)
            self.reset = gui.add_button("Reset", icon=viser.Icon.REFRESH)
            self.defaults = gui.add_button(
                "Defaults",
                icon=viser.Icon.ARROW_BACK_UP,
                hint="every setting back to the scenario's own (τ, ε, r, λ, filter, mode, tracker …); the run goes on",
            )
            lo, hi = TIME_SCALE_RANGE
            self.time_scale = gui.add_slider(
                "Time scale (×)",
                lo,
                hi,
                0.05,
                runner.time_scale,
                hint="the pace of the simulation, × real time (0.05: a sudden start's first second lasts 20 s); "
                "the status line shows the pace reached",
            )
            self.scenario = gui.add_dropdown("Scenario", scenarios, initial_value=scenario)
            self.repeat = gui.add_checkbox(
                "Repeat the scenario", runner.repeat, hint="start again 1.5 s after the scenario's end"
            )
            self.mode = gui.add_dropdown("Mode", tuple(MODE_LABELS.values()), initial_value=MODE_LABELS[settings.mode])
        with gui.add_folder("Stages"):
            self.force = {k: gui.add_button(f"Force stage {k}") for k in (1, 2, 3)}
            self.auto = gui.add_button("Auto switching", icon=viser.Icon.ARROWS_SHUFFLE)
            self.capture = gui.add_button("Capture s_d", icon=viser.Icon.CAMERA)
        with gui.add_folder("Pipeline"):
            self.band = BandControls(gui, self, self.writes)
            self.taus, self.tau_ms, self.band_auto = self.band.slider, self.band.tau_ms, self.band.auto
            self.filter_kind = gui.add_dropdown(
                "Noise filter", FILTER_KINDS, initial_value=settings.pipeline.filter.kind
            )
            for key in ("filter_window", "window", "eps", "r"):
                self._add_slider(gui, key)
        with gui.add_folder("Event tracker", expand_by_default=False):
            self.source = gui.add_dropdown(
                "Stage 2 source",
                tuple(sm.SOURCE_LABELS.values()),
                initial_value=sm.SOURCE_LABELS[settings.source],
                hint="where stage 2 takes its four points: the paper's AVF (transitions) or the event-by-event "
                "cluster tracker (jAER style); the tracker's clusters are drawn on the event image either way "
                "once it runs",
            )
            self.tracker_note = gui.add_markdown(
                "*A tracker change takes effect at the next packet and restarts the tracker: its clusters "
                "are rebuilt from the next events.*"
            )
            for spec in sm.TRACKER_SLIDERS:
                self._add_slider(gui, spec.key)
        with gui.add_folder("Servo"):
            for key in ("lambda", "lambda_classical", "speed"):
                self._add_slider(gui, key)
            self.render_rgb = gui.add_checkbox(
                "Always render the conventional camera",
                bool(getattr(settings, "render_rgb", False)),
                hint="otherwise it is rendered only when stage 3 may need it (each frame costs ~15 ms of the loop)",
            )
        self._wire()

    # ------------------------------------------------------------------ building
    def _add_slider(self, gui: viser.GuiApi, key: str) -> None:
        spec = sm.SLIDER_BY_KEY[key]
        handle = gui.add_slider(
            spec.label, spec.min, spec.max, spec.step, spec.clamp(spec.get(self.settings)), hint=spec.hint
        )
        self.handles[key] = handle

        @handle.on_update
        async def _(event: viser.GuiEvent, spec=spec, handle=handle) -> None:
            self._change(event.client, handle, lambda s: spec.apply(s, handle.value), lambda s: spec.get(s))

    def _wire(self) -> None:
        r = self._runner

        self.play.on_click(self._guard("play", lambda c: r.play()))
        self.pause.on_click(self._guard("pause", lambda c: r.pause()))
        self.step.on_click(self._guard("step", lambda c: r.step_once()))
        self.reset.on_click(self._guard("reset", lambda c: r.reset(c)))
        self.defaults.on_click(self._guard("restore the scenario's defaults", self._restore_defaults))
        self.time_scale.on_update(self._guard("set the time scale", self._set_time_scale))
        self.capture.on_click(
            self._guard("capture s_d", lambda c: r.submit("capture s_d", lambda loop: loop.capture_sd(), c))
        )
        self.auto.on_click(self._guard("return to automatic switching", lambda c: self._force(c, None)))
        for k, button in self.force.items():
            button.on_click(self._guard(f"force stage {k}", lambda c, k=k: self._force(c, k)))

        @self.render_rgb.on_update
        async def _(event: viser.GuiEvent) -> None:
            self._change(
                event.client,
                self.render_rgb,
                lambda s: sm.replace_path(s, "render_rgb", bool(self.render_rgb.value)),
                lambda s: bool(s.render_rgb),
            )

        self.scenario.on_update(self._guard("load the scenario", self._scenario_from_gui))

        @self.source.on_update
        async def _(event: viser.GuiEvent) -> None:
            self._change(event.client, self.source, self._source_from_gui, lambda s: sm.SOURCE_LABELS[s.source])
            with self.lock:  # the λ slider shows the gain the source brought: a change from elsewhere
                spec = sm.SLIDER_BY_KEY["lambda"]
                self.writes.put(self.handles["lambda"], spec.clamp(spec.get(self.settings)))

        self.repeat.on_update(self._guard("set repeat", lambda c: r.set_repeat(self.repeat.value)))

        @self.mode.on_update
        async def _(event: viser.GuiEvent) -> None:
            self._change(event.client, self.mode, self._mode_from_gui, lambda s: MODE_LABELS[s.mode])

        @self.filter_kind.on_update
        async def _(event: viser.GuiEvent) -> None:
            self._change(
                event.client,
                self.filter_kind,
                lambda s: sm.replace_path(s, "pipeline.filter.kind", self.filter_kind.value),
                lambda s: s.pipeline.filter.kind,
            )
            with self.lock:  # the one window slider now shows the other kind's window: a change from elsewhere
                spec = sm.SLIDER_BY_KEY["filter_window"]
                self.writes.put(self.handles["filter_window"], spec.clamp(spec.get(self.settings)))

    def _scenario_from_gui(self, client: viser.ClientHandle | None) -> None:
        name = self.scenario.value
        if name == self.scenario_in_force:
            return  # the dropdown shows what a preset or a rebuild loaded
        self.scenario_in_force = name
        self._runner.set_scenario(name, client)

    def _source_from_gui(self, s: LoopSettings) -> LoopSettings:
        label = self.source.value
        if label not in sm.SOURCE_BY_LABEL:
            raise ValueError(f"stage 2 source must be one of {tuple(sm.SOURCE_LABELS.values())}, got {label!r}")
        source = sm.SOURCE_BY_LABEL[label]
        if source == s.source:
            return s
        return s.with_source(source, self._robot_top(self.scenario_in_force))  # a source brings its own gain

    def _mode_from_gui(self, s: LoopSettings) -> LoopSettings:
        label = self.mode.value
        if label not in MODE_BY_LABEL:
            raise ValueError(f"mode must be one of {tuple(MODE_LABELS.values())}, got {label!r}")
        return sm.replace_path(s, "mode", MODE_BY_LABEL[label])

    # ----------------------------------------------------------------- behaviour
    def _change(
        self,
        client: viser.ClientHandle | None,
        handle: viser.GuiInputHandle,
        build: Callable[[LoopSettings], LoopSettings],
        shown: Callable[[LoopSettings], object],
    ) -> None:
        """Validate and apply one control change; on bad input notify and put the control back."""
        with self.lock:
            if handle.value == shown(self.settings):
                return  # already in force (an echo of adopt() or of a revert)
            try:
                new = build(self.settings)
            except (ValueError, TypeError) as exc:
                good = shown(self.settings)
                self._notify(client, "Value not accepted", f"{exc}. Kept {good!r}.")
                self.writes.put(handle, good)
                return
            except Exception as exc:  # anything else: report, never raise into viser
                log.exception("control callback failed")
                self._notify(client, "Control failed", str(exc))
                return
            self.writes.received(handle)
            if new == self.settings:
                return
            self.settings = new
        self._runner.request_settings(new, client)

    def _force(self, client: viser.ClientHandle | None, stage: int | None) -> None:
        """Pin ``stage`` (None: automatic switching) through the settings, like every other change."""
        if stage in (2, 3) and not self._has_sd(stage):
            raise ValueError(
                f"stage {stage} servos towards s_d, which does not exist yet for its camera; press 'Capture s_d' first"
            )
        with self.lock:
            new = sm.replace_path(self.settings, "forced_stage", stage)
            self.settings = new
        self._runner.request_settings(new, client)

    def adopt(self, settings: LoopSettings, scenario: str | None = None) -> None:
        """Show ``settings`` (a new loop's, or Defaults) and ``scenario`` in every control without sending them
        back: a control is written only where it shows something else (:meth:`Writes.put`)."""
        w = self.writes
        with self.lock:
            self.settings = settings
            if scenario is not None:
                self.scenario_in_force = scenario
                w.put(self.scenario, scenario)
            w.put(self.source, sm.SOURCE_LABELS[settings.source])
            for key, handle in self.handles.items():
                spec = sm.SLIDER_BY_KEY[key]
                w.put(handle, spec.clamp(spec.get(settings)))
            self.band.adopt(settings)
            w.put(self.filter_kind, settings.pipeline.filter.kind)
            w.put(self.mode, MODE_LABELS[settings.mode])
            w.put(self.render_rgb, bool(settings.render_rgb))

    def _restore_defaults(self, client: viser.ClientHandle | None) -> None:
        """Every setting back to the scenario's own (its TOML or built-in definition); the run goes on."""
        settings = self._defaults(self.scenario_in_force)
        self.adopt(settings)
        self._runner.request_settings(settings, client)

    def flush_writes(self) -> None:
        """Resend a control's value that an app write may have crossed, once the control is quiet (GUI thread)."""
        with self.lock:
            self.writes.flush()

    # -------------------------------------------------------- for BandControls
    def notify(self, client: viser.ClientHandle | None, title: str, body: str) -> None:
        self._notify(client, title, body)

    def request(self, settings: LoopSettings, client: viser.ClientHandle | None) -> None:
        """Hand ``settings`` to the sim thread (applied at the next step; shown at once when paused)."""
        self._runner.request_settings(settings, client)

    def _set_time_scale(self, client: viser.ClientHandle | None) -> None:
        try:
            self._runner.set_time_scale(self.time_scale.value, client)
        except ValueError:
            self.time_scale.value = self._runner.time_scale  # the control shows the scale in force
            raise

    def _guard(
        self, what: str, fn: Callable[[viser.ClientHandle | None], None]
    ) -> Callable[[viser.GuiEvent], Awaitable[None]]:
        """A button/dropdown callback that turns any exception into a notification in the tab that sent it."""
        return guarded(lambda client, title, body: self._notify(client, title, body), what, fn)

    def sync(self, playing: bool) -> None:
        """Reflect the runner's state in the controls (called by the GUI thread)."""
        if self.play.disabled != playing:
            self.play.disabled = playing
            self.pause.disabled = not playing
