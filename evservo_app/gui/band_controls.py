"""The band of interest [τ1, τ2]: a range slider (log10 µs), two number fields (ms) and 'Band follows τ_b'.

The three τ controls show one band, :attr:`BandControls.shown` (µs): the user's band when it is fixed,
else the band stage 1 placed around τ_b, as the loop reports it (:meth:`BandControls.show_in_use`).
A value a control sends is checked (:func:`evservo_app.logic.settings_map.check_band_us`: positive,
τ1 < τ2, within the slider's track), becomes the band in force (fixed) and is shown in the *other* τ
controls; the control that sent it is never written back (no echo). A value equal to the band shown
(in that control's units: log10 µs rounded to the slider's step, ms to 1 µs) is an echo of the
app's own write and changes nothing. Bad input notifies the tab that sent it and
puts that control back to the band shown.

Writes go through :class:`~evservo_app.gui.writes.Writes`, the app's one way to put a value into a control.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import viser

from ..logic import settings_map as sm
from .writes import Writes

if TYPE_CHECKING:
    from evservo.loop import LoopSettings

    from .controls import Controls


class BandControls:
    """Builds the τ controls in the current GUI container; ``owner`` holds the settings in force and their lock."""

    def __init__(self, gui: viser.GuiApi, owner: Controls, writes: Writes) -> None:
        self._owner = owner
        self._writes = writes
        settings = owner.settings
        self.shown: tuple[int, int] = sm.band_of(settings)
        ms1, ms2 = sm.ms_of_band(self.shown)
        self.slider = gui.add_multi_slider(
            "τ1 / τ2 (log10 µs)",
            sm.LOG_TAU_MIN,
            sm.LOG_TAU_MAX,
            sm.LOG_TAU_STEP,
            sm.log_of_band(self.shown),
            min_range=sm.LOG_TAU_MIN_RANGE,
            marks=((3.0, "1 ms"), (4.0, "10 ms"), (5.0, "0.1 s"), (6.0, "1 s")),
            hint="your band of interest τ1 ≤ Δt ≤ τ2 (the handles cannot cross; type the values below when "
            "they overlap); moving it fixes the band. While 'Band follows τ_b' is on, the slider and the "
            "fields show the band stage 1 placed",
        )
        self.tau_ms = {
            1: gui.add_number(
                "τ1 (ms)", ms1, step=sm.TAU_FIELD_STEP_MS, hint="lower edge of the band (ms); typing it fixes the band"
            ),
            2: gui.add_number(
                "τ2 (ms)", ms2, step=sm.TAU_FIELD_STEP_MS, hint="upper edge of the band (ms); typing it fixes the band"
            ),
        }
        self.auto = gui.add_checkbox(
            "Band follows τ_b",
            not sm.band_fixed(settings),
            hint="in stage 1 the band is placed around the dominant transition time τ_b; turning it off "
            "keeps the band shown",
        )
        self._wire()

    # ------------------------------------------------------------------ wiring
    def _wire(self) -> None:
        @self.slider.on_update
        async def _(event: viser.GuiEvent) -> None:
            self._from_control(event.client, self.slider, self._dragged)

        @self.tau_ms[1].on_update
        async def _(event: viser.GuiEvent) -> None:
            self._from_control(event.client, self.tau_ms[1], lambda: self._typed(1))

        @self.tau_ms[2].on_update
        async def _(event: viser.GuiEvent) -> None:
            self._from_control(event.client, self.tau_ms[2], lambda: self._typed(2))

        @self.auto.on_update
        async def _(event: viser.GuiEvent) -> None:
            self._auto_changed(event.client)

    def _dragged(self) -> tuple[int, int]:
        """The band of the range slider; a handle still where the app put it keeps the band's edge exactly
        (dragging τ1 does not move τ2 by the slider's rounding to 0.01 in log10 µs)."""
        band = sm.band_from_log(self.slider.value)
        kept = sm.log_of_band(self.shown)
        edges = tuple(self.shown[i] if self.slider.value[i] == kept[i] else band[i] for i in (0, 1))
        return sm.check_band_us(*edges)

    def _typed(self, which: int) -> tuple[int, int]:
        """The band with field ``which`` (1: τ1, 2: τ2) at its typed value (ms) and the other edge as shown."""
        value = self.tau_ms[which].value
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"τ{which} must be a number of ms, got {value!r}")
        us = float(value) * 1000.0
        return sm.check_band_us(us, self.shown[1]) if which == 1 else sm.check_band_us(self.shown[0], us)

    # --------------------------------------------------------------- behaviour
    def _from_control(
        self, client: viser.ClientHandle | None, sender: viser.GuiInputHandle, read: Callable[[], tuple[int, int]]
    ) -> None:
        """A τ control sent a value: check it, make it the band in force, show it in the other τ controls."""
        owner = self._owner
        with owner.lock:
            if sender.value == self._value_for(sender, self.shown):
                return  # what it shows already, in its own units: an echo of the app's own write
            try:
                band = read()
            except (ValueError, TypeError) as exc:
                kept = f"Kept τ1 = {self.shown[0] / 1000:g} ms, τ2 = {self.shown[1] / 1000:g} ms."
                owner.notify(client, "Value not accepted", f"{exc}. {kept}")
                self._writes.put(sender, self._value_for(sender, self.shown))
                return
            if band == self.shown:
                return  # the same band (a step finer than the control): nothing changes
            new = sm.set_band(owner.settings, band)
            owner.settings = new
            self.shown = band
            self._writes.received(sender)
            for handle in (self.slider, self.tau_ms[1], self.tau_ms[2]):
                if handle is not sender:
                    self._writes.put(handle, self._value_for(handle, band))
            self._writes.put(self.auto, False)
        owner.request(new, client)

    def _auto_changed(self, client: viser.ClientHandle | None) -> None:
        owner = self._owner
        with owner.lock:
            follows = bool(self.auto.value)
            if follows == (not sm.band_fixed(owner.settings)):
                return  # in force already (an echo of the app's own write)
            if not sm.has_path(owner.settings, "stages.band_fixed_by_user"):
                owner.notify(client, "Value not accepted", "these settings have no stage machine to place the band")
                self._writes.put(self.auto, False)
                return
            if follows:
                new = sm.replace_path(owner.settings, "stages.band_fixed_by_user", False)
            else:  # keep the band the user sees (the one stage 1 placed), not the settings' older one
                new = sm.set_band(owner.settings, self.shown)
            owner.settings = new
            self._writes.received(self.auto)
        owner.request(new, client)

    @staticmethod
    def _ms(band: tuple[int, int], which: int) -> float:
        return sm.ms_of_band(band)[which - 1]

    def _value_for(self, handle: viser.GuiInputHandle, band: tuple[int, int]) -> object:
        if handle is self.slider:
            return sm.log_of_band(band)
        return self._ms(band, 1 if handle is self.tau_ms[1] else 2)

    def _show(self, band: tuple[int, int]) -> None:
        """Put ``band`` (µs) into the three τ controls (caller holds the owner's lock)."""
        self.shown = band
        self._writes.put(self.slider, sm.log_of_band(band))
        self._writes.put(self.tau_ms[1], self._ms(band, 1))
        self._writes.put(self.tau_ms[2], self._ms(band, 2))

    # ------------------------------------------------------------ from elsewhere
    def adopt(self, settings: LoopSettings) -> None:
        """Show the band of ``settings`` (a preset, a scenario load, Defaults: from elsewhere; lock held)."""
        self._show(sm.band_of(settings))
        self._writes.put(self.auto, not sm.band_fixed(settings))

    def show_in_use(self, band_us: tuple[float, float] | None) -> None:
        """While the band follows τ_b, show the band the loop uses (``band_us``, µs; GUI thread). Nothing
        happens once the user fixed the band: a control they move is never overwritten."""
        if band_us is None:
            return
        band = (int(round(band_us[0])), int(round(band_us[1])))
        with self._owner.lock:
            if sm.band_fixed(self._owner.settings) or band == self.shown:
                return
            self._show(band)
