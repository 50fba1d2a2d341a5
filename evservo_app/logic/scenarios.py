"""The app's scenarios: the built-in ones by name and the settings each starts with."""

from __future__ import annotations

from evservo.loop import BUILTIN, LoopSettings, load_scenario


def scenario_names() -> tuple[str, ...]:
    """The built-in scenarios, the paper's sudden start first."""
    return tuple(BUILTIN)


def default_settings(scenario: str) -> LoopSettings:
    """The settings scenario ``scenario`` asks for (what the controls start from)."""
    return load_scenario(scenario).settings


def scenario_robot_top(scenario: str) -> str:
    """The robot top scenario ``scenario`` runs (whose gains a change of source loads)."""
    return load_scenario(scenario).robot_top
