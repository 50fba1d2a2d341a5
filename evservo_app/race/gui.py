"""The race, latency budget and preset controls, and the race's display (two columns, one plot, a verdict).

Controls only change the app's :class:`~evservo_app.race.plan.LoopPlan` (and settings) and ask the runner for
a new loop: a race (on, off, another pair) or a preset builds it now; a latency budget change is
checked at once and built at the next Reset (a loop's cameras are fixed when it is built). No numerics
in callbacks: the budget's figures come from :mod:`evservo_app.race.budget`, the verdict from
:mod:`evservo_app.race.loop`, both computed outside the GUI.

In race mode the two usual image columns are hidden and two race columns show instead, arm A at the
left edge and B beside it, each in its own colour (:data:`evservo_app.race.loop.ARM_RGB`); column A ends
with the verdict line (also in the control panel's Race folder), column B with both image errors on
one plot; the 3D view draws arm B's world beside A's (:data:`B_OFFSET_Y_M`).
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from dataclasses import replace
from typing import TYPE_CHECKING, Protocol

import numpy as np
import viser

from ..gui.panels import ImageSlot
from ..gui.scene import Scene3D
from ..logic import drawing
from ..logic.images import EVENT_SCALE, render_events, render_rgb
from ..logic.notify import Notify, guarded
from ..logic.runner import Published
from ..logic.scenarios import default_settings
from ..logic.settings_map import set_all
from ..logic.text import md_text
from ..logic.view import View, view_of
from .budget import BUDGET_SLIDERS, LatencyBudget, apply_budget, budget_markdown
from .loop import ARM_RGB, RACE_PAIRS, RaceSide, RaceState
from .plan import LoopPlan, PlanHolder
from .presets import PRESET_BY_NAME, PRESETS

if TYPE_CHECKING:
    from evservo.loop import LoopSettings, Scenario

log = logging.getLogger("evservo.app")

B_OFFSET_Y_M = 1.3
"""Arm B's world is drawn this far along world +y from A's (the table is 1.0 m wide)."""
RACE_CAMERA = ((3.6, 0.65, 2.0), (0.45, 0.65, 0.0))
"""The 3D view's camera (position, look-at) when a race starts: both worlds side by side, A left."""
NO_PRESET = "choose a preset …"
TITLE_RACE = "Image error (px): arm A amber, arm B cyan"
PANEL_W = 384


def _rgb_hex(rgb: tuple[int, int, int]) -> str:
    return "#{:02x}{:02x}{:02x}".format(*rgb)


def render_arm(view: View, side: RaceSide, arm: str) -> np.ndarray:
    """Arm ``arm``'s active camera: the frame camera for a classical arm, the event image otherwise;
    a border in the arm's colour and its name."""
    img = render_rgb(view) if side.mode == "classical" else render_events(view)
    if side.mode == "classical" and img.shape[1] != PANEL_W:
        img, _ = drawing.fit_width(img, PANEL_W)
    drawing.draw_frame(img, ARM_RGB[arm])
    h = img.shape[0]
    text = f"arm {arm}: {side.label}"
    import cv2

    cv2.rectangle(img, (0, h - 26), (12 + 9 * len(text), h), (0, 0, 0), -1)
    cv2.putText(img, text, (8, h - 8), cv2.FONT_HERSHEY_SIMPLEX, 0.55, ARM_RGB[arm], 1, cv2.LINE_AA)
    return img


def arm_markdown(view: View, first_s: float | None, arm: str, side, max_error_px: float | None = None) -> str:
    err = f"{view.error_px:.1f} px" if view.error_px is not None and np.isfinite(view.error_px) else "–"
    if max_error_px is not None and np.isfinite(max_error_px):
        err += f" (max {max_error_px:.1f} px)"
    first = f"{first_s * 1e3:.0f} ms after the start" if first_s is not None else "not yet"
    gain = view.lambda_classical_per_s if side.mode == "classical" else view.lambda_per_s
    gain_text = f", λ {gain:g} /s" if gain is not None else ""  # each arm's own (an arm on another source: its own)
    return (
        f"<span style='color:{_rgb_hex(ARM_RGB[arm])}'>**Arm {arm}: {md_text(side.label)}**</span> "
        f"(mode {md_text(side.mode)}, source {md_text(side.source)}{gain_text})  \n"
        f"stage {view.stage} · error {err} · first command {first}" + ("  \n**TARGET LOST**" if view.lost else "")
    )


class LoopRebuilder(Protocol):
    """What the race controls need of the sim thread (:class:`~evservo_app.logic.runner.SimRunner`):
    a new loop now, or at the next reset."""

    def rebuild(
        self, settings: LoopSettings | None = None, client: viser.ClientHandle | None = None, name: str | None = None
    ) -> None: ...

    def rebuild_at_reset(self) -> None: ...


class RaceGUI:
    """Builds the Presets, Race and Latency budget folders in the current container and the two race
    columns; :meth:`update` refreshes them from a published snapshot (GUI thread).

    What it touches of the app, and nothing more: ``plans`` (the :class:`PlanHolder` the loop factory
    reads: race pair and budget), ``runner`` (to build the next loop), ``settings()`` (the settings in
    force, which a new race keeps), ``first`` (the scenario running when the app starts: the budget
    sliders' initial values), ``normal_panels`` (the two image columns a race hides) and ``notify``."""

    def __init__(
        self,
        server: viser.ViserServer,
        *,
        plans: PlanHolder,
        runner: LoopRebuilder,
        settings: Callable[[], LoopSettings],
        first: Scenario | None,
        normal_panels: tuple[viser.PanelHandle, ...],
        notify: Notify,
    ) -> None:
        gui = server.gui
        self._server, self._notify = server, notify
        self._plans, self._runner, self._settings = plans, runner, settings
        self._normal = normal_panels
        self._lock = threading.Lock()
        self._racing = False
        self._n = 0
        self.budget = LatencyBudget.of(first) if first is not None and hasattr(first, "frame_camera") else None
        with gui.add_folder("Presets", expand_by_default=False):
            self.preset = gui.add_dropdown(
                "Preset",
                (NO_PRESET,) + tuple(p.name for p in PRESETS),
                initial_value=NO_PRESET,
                hint="named by their conditions; each sets the scenario, stage 2's source, the race pair, the "
                "latency budget and both gains (each source's highest stable one), then starts the race",
            )
            self.load_preset = gui.add_button("Load preset", icon=viser.Icon.PLAYER_PLAY)
        with gui.add_folder("Race"):
            self.race_on = gui.add_checkbox(
                "Race mode",
                False,
                hint="two arms, each with its own world and cameras, over the same robot path, stepped together; "
                "each takes the settings here with its own mode and source. Starting or changing a race "
                "resets the simulation (and takes a pending latency budget)",
            )
            self.pair = gui.add_dropdown("Race pair (A vs B)", tuple(RACE_PAIRS), initial_value=next(iter(RACE_PAIRS)))
            self.verdict = gui.add_markdown("Race mode off")
        with gui.add_folder("Latency budget", expand_by_default=False):
            self.sliders: dict[str, viser.GuiSliderHandle[float]] = {}
            b = self.budget or LatencyBudget()
            for spec in BUDGET_SLIDERS:
                self.sliders[spec.key] = gui.add_slider(
                    spec.label, spec.min, spec.max, spec.step, spec.clamp(spec.get(b)), hint=spec.hint
                )
            self.budget_text = gui.add_markdown("")
        empty = drawing.blank((128 * EVENT_SCALE, 128 * EVENT_SCALE))
        self.columns, self.images, self.texts = {}, {}, {}
        for arm in ("B", "A"):  # docked B first: A ends at the left edge
            panel = gui.add_panel(visible=False)
            with panel.add_tab(f"Race · arm {arm}", viser.Icon.FLAG):
                self.texts[arm] = gui.add_markdown(f"arm {arm}")
                self.images[arm] = gui.add_image(empty, label=f"Race arm {arm} · active camera", format="jpeg")
                if arm == "A":
                    self.verdict_column = gui.add_markdown("")
                else:
                    self.plot = self._add_plot(gui)
            panel.dock_left()
            self.columns[arm] = panel
        self._image_slots = {arm: ImageSlot(handle) for arm, handle in self.images.items()}  # sent when changed
        for panel in self.columns.values():  # once both are docked, so that the two columns match
            panel.set_width(PANEL_W + 16)
        self._b_root = server.scene.add_frame("/race_b", show_axes=False, position=(0.0, B_OFFSET_Y_M, 0.0))
        self._b_root.visible = False
        self.scene_b: Scene3D | None = None
        self.labels = {
            arm: server.scene.add_label(
                f"/race_label_{arm}", f"arm {arm}", position=(0.3, dy, 1.0), visible=False, font_screen_scale=1.4
            )
            for arm, dy in (("A", 0.0), ("B", B_OFFSET_Y_M))
        }
        self._wire()

    @staticmethod
    def _add_plot(gui: viser.GuiApi) -> viser.GuiUplotHandle:
        return gui.add_uplot(
            (np.array([0.0, 1.0]), np.zeros(2), np.zeros(2)),
            (
                {"label": "t (s)"},
                {"label": "A", "stroke": _rgb_hex(ARM_RGB["A"]), "width": 2, "points": {"show": False}},
                {"label": "B", "stroke": _rgb_hex(ARM_RGB["B"]), "width": 2, "points": {"show": False}},
            ),
            title=TITLE_RACE,
            scales={"x": {"time": False, "auto": True}, "y": {"auto": True}},
            axes=({"label": "sim time (s)"}, {"label": "error (px)"}),
            legend={"show": True, "live": False},
            aspect=1.4,
        )

    # ----------------------------------------------------------------- controls
    def _wire(self) -> None:
        g = lambda what, fn: guarded(lambda c, t, b: self._notify(c, t, b), what, fn)  # noqa: E731
        self.load_preset.on_click(g("load the preset", self._apply_preset))
        self.race_on.on_update(g("start or stop the race", self._race_changed))
        self.pair.on_update(g("change the race pair", self._race_changed))
        for key, handle in self.sliders.items():
            handle.on_update(g("change the latency budget", lambda c, key=key: self._budget_changed(c, key)))

    def _race_changed(self, client: viser.ClientHandle | None) -> None:
        race = self.pair.value if self.race_on.value else None
        with self._lock:
            plan = self._plans.plan
            if race == plan.race:
                return  # an echo of a preset or already in force
            if race is not None and race not in RACE_PAIRS:
                raise ValueError(f"race pair must be one of {tuple(RACE_PAIRS)}, got {race!r}")
            self._plans.plan = replace(plan, race=race)
        self._runner.rebuild(self._settings(), client)
        if race is not None:
            self._race_camera()

    def _slider_budget(self) -> LatencyBudget:
        return set_all(LatencyBudget(), {spec: float(self.sliders[spec.key].value) for spec in BUDGET_SLIDERS})

    def _budget_changed(self, client: viser.ClientHandle | None, key: str) -> None:
        with self._lock:
            current = self._plans.plan.budget or self.budget
            try:
                new = self._slider_budget()
            except (ValueError, TypeError) as exc:
                spec = next(s for s in BUDGET_SLIDERS if s.key == key)
                good = spec.get(current) if current is not None else None
                self._notify(client, "Latency budget not accepted", f"{exc}. Kept {good!r}.")
                if good is not None and self.sliders[key].value != good:
                    self.sliders[key].value = good
                return
            if new == current:
                return
            self._plans.plan = replace(self._plans.plan, budget=new)
        self._runner.rebuild_at_reset()

    def _apply_preset(self, client: viser.ClientHandle | None) -> None:
        name = self.preset.value
        if name == NO_PRESET:
            raise ValueError("choose a preset in the list first")
        if name not in PRESET_BY_NAME:
            raise ValueError(f"unknown preset {name!r}; choose one of {tuple(PRESET_BY_NAME)}")
        p = PRESET_BY_NAME[name]
        settings = p.settings(default_settings(p.scenario))
        with self._lock:
            self._plans.plan = p.plan
            self.show_plan(p.plan)
        self._runner.rebuild(settings, client, name=p.scenario)
        self._race_camera()

    def show_plan(self, plan: LoopPlan) -> None:
        """Put the race and budget controls to ``plan`` (their callbacks then see no change)."""
        if plan.race is not None:
            self.pair.value = plan.race
        self.race_on.value = plan.race is not None
        if plan.budget is not None:
            for spec in BUDGET_SLIDERS:
                self.sliders[spec.key].value = spec.clamp(spec.get(plan.budget))

    def _race_camera(self) -> None:
        position, look_at = RACE_CAMERA
        for client in self._server.get_clients().values():
            client.camera.position = position
            client.camera.look_at = look_at

    # ------------------------------------------------------------------ display
    def update(self, pub: Published, view_a: View | None, move_scene: bool, plot_now: bool = False) -> None:
        """Refresh from ``pub`` (GUI thread): the budget text always, the race columns when racing; the error
        plot every third call, or now with ``plot_now`` (a step at the timeline's cursor: drawn once)."""
        self._n += 1
        if self._n % 5 == 1:
            self._budget_text(pub)
        race: RaceState | None = getattr(pub, "race", None)
        self._show_race(race is not None)
        if race is None:
            return
        if view_a is None:  # the app passes arm A's view, already built under race.a_settings (main.shown_view)
            view_a = view_of(pub.snapshot, pub.window, race.a_settings)
        view_b = view_of(race.b_snapshot, race.b_window, race.b_settings)
        worst = race.max_errors_px()
        for i, (arm, view) in enumerate((("A", view_a), ("B", view_b))):
            self._image_slots[arm].show(render_arm(view, race.sides[i], arm))
            self.texts[arm].content = arm_markdown(view, race.first_s[i], arm, race.sides[i], worst[i])
        self.verdict.content = race.verdict
        self.verdict_column.content = race.verdict
        if plot_now or self._n % 3 == 0:
            self.plot.data = race.plot_data()
        if move_scene:
            if self.scene_b is None:
                self.scene_b = Scene3D(self._server, prefix="/race_b")
            self.scene_b.update(view_b, pub.scenario_obj)
            for arm, side in zip(("A", "B"), race.sides):
                self.labels[arm].text = f"arm {arm}: {side.label}"

    def _show_race(self, on: bool) -> None:
        if on == self._racing:
            return
        self._racing = on
        for panel in self.columns.values():
            panel.visible = on
            if on:
                panel.set_width(PANEL_W + 16)  # a docked column shown later takes the default width otherwise
        for panel in self._normal:
            panel.visible = not on
        self._b_root.visible = on
        for label in self.labels.values():
            label.visible = on
        if not on:
            self.verdict.content = "Race mode off"

    def _budget_text(self, pub: Published) -> None:
        sc = pub.scenario_obj
        if sc is None or not hasattr(sc, "frame_camera"):
            self.budget_text.content = "*no simulation in force (a recording replays)*"
            return
        snap = pub.snapshot
        steps = getattr(snap, "step_index", 0) or 0
        total = getattr(snap, "timing_total_s", None) or {}
        compute = 1e3 * (total.get("pipeline", 0.0) + total.get("control", 0.0)) / steps if steps else None
        plan_budget = self._plans.plan.budget
        pending = apply_budget(sc, plan_budget) if plan_budget is not None else None
        self.budget_text.content = budget_markdown(sc, compute, pending)
