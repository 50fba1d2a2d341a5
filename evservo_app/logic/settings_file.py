"""Settings you can keep: the app's settings as a scenario TOML file, and such a file loaded back.

Pure functions and one small registry, no viser (the GUI is :mod:`evservo_app.gui.settings_file`).

- :func:`export_text` writes the scenario the loop runs with the settings the controls hold, through the
  core's writer (:func:`evservo.loop.scenario_dump.scenario_to_toml`): the units are the command line's
  (τ, ε and the other pipeline times in µs, where the page shows ms), and ``evservo run FILE.toml`` (or
  ``--config``) runs the same run headless from t = 0.
- :func:`read_settings_file` checks an uploaded or server file (size, UTF-8, TOML, every key by the core's
  loader) and returns its :class:`~evservo.loop.Scenario`, or raises one ``ValueError`` line naming the
  file, the line or key, and the fix. Nothing is changed before it returns.
- :func:`same_world` says whether a loaded scenario differs from the running one in its settings only
  (then the settings are applied and the run goes on, as Defaults does); otherwise the app loads it as a
  new scenario, kept in a :class:`ScenarioBook` under a name the scenario dropdown shows.
"""

from __future__ import annotations

import re
import threading
from dataclasses import replace
from typing import TYPE_CHECKING

from evservo.loop.scenario_toml import MAX_TOML_BYTES

if TYPE_CHECKING:
    from evservo.loop import LoopSettings, Scenario

SUFFIX = ".toml"
_UNSAFE = re.compile(r"[^A-Za-z0-9._-]+")


def export_filename(scenario: Scenario) -> str:
    """``<scenario name>-settings.toml``, with anything but letters, digits, ``.``, ``_`` and ``-`` made ``_``."""
    stem = _UNSAFE.sub("_", scenario.name).strip("._") or "scenario"
    return f"{stem[:80]}-settings{SUFFIX}"


def export_scenario(scenario: Scenario, settings: LoopSettings) -> Scenario:
    """``scenario`` (the loop's: world, robots, sensors, latency budget) with the controls' ``settings``."""
    return replace(scenario, settings=settings)


def export_text(scenario: Scenario, settings: LoopSettings) -> tuple[str, str]:
    """(file name, TOML text) of :func:`export_scenario`."""
    from evservo.loop.scenario_dump import scenario_to_toml

    sc = export_scenario(scenario, settings)
    return export_filename(sc), scenario_to_toml(sc)


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def read_settings_file(name: str, content: bytes) -> Scenario:
    """The scenario in the file ``name`` of bytes ``content`` (module docstring); ``ValueError`` in one line."""
    from evservo.loop.scenario_toml import scenario_from_text

    shown = (name or "the file")[:200]
    if not shown.lower().endswith(SUFFIX):
        raise ValueError(f"{shown} is not a settings file: export one with 'Export settings' (a .toml file)")
    if len(content) > MAX_TOML_BYTES:
        raise ValueError(
            f"{shown} is larger than a settings file can be ({MAX_TOML_BYTES // 1024} KiB); is it really one?"
        )
    if not content.strip():
        raise ValueError(f"{shown} is empty; export the settings with 'Export settings' and load that file")
    try:
        text = content.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ValueError(
            f"{shown}: not UTF-8 text (byte {exc.start} is 0x{content[exc.start]:02x}); save the file as UTF-8"
        ) from None
    try:
        return scenario_from_text(text, shown)
    except ValueError as exc:
        raise ValueError(_one_line(exc)) from None


def same_world(a: Scenario, b: Scenario) -> bool:
    """Whether ``a`` and ``b`` differ in their settings only (name and description included in the rest)."""
    return replace(a, settings=b.settings) == b


class ScenarioBook:
    """Scenarios loaded from files, by the name the scenario dropdown shows; read by the loop factory (the sim
    thread), written by the GUI (viser's thread): one dict, replaced whole under a lock."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._by_name: dict[str, Scenario] = {}

    def add(self, scenario: Scenario, taken: tuple[str, ...]) -> str:
        """Keep ``scenario``; the name it is shown under: its own, unless ``taken`` (the dropdown's other
        entries) holds it, then ``<name> (file)``, ``<name> (file 2)``, …"""
        with self._lock:
            label, n = scenario.name, 1
            while label in taken and self._by_name.get(label) != scenario:
                label = f"{scenario.name} (file)" if n == 1 else f"{scenario.name} (file {n})"
                n += 1
            self._by_name = {**self._by_name, label: scenario}
            return label

    def get(self, name: str) -> Scenario | None:
        return self._by_name.get(name)

    def __contains__(self, name: str) -> bool:
        return name in self._by_name

    def scenario(self, name: str) -> Scenario:
        """The scenario ``name``: a loaded one, else a built-in or TOML path (:func:`evservo.loop.load_scenario`)."""
        found = self._by_name.get(name)
        if found is not None:
            return found
        from evservo.loop import load_scenario

        return load_scenario(name)

    def settings(self, name: str) -> LoopSettings:
        """The settings scenario ``name`` starts with (what Defaults restores)."""
        return self.scenario(name).settings
