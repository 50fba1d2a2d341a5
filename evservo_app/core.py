"""The app's link to the headless core: scenarios, their settings, and the loop factory."""

from __future__ import annotations

from collections.abc import Callable

from evservo.loop import BUILTIN, ClosedLoop, LoopSettings, load_scenario


def scenario_names() -> tuple[str, ...]:
    """The built-in scenarios, the paper's sudden start first."""
    return tuple(BUILTIN)


def default_settings(scenario: str) -> LoopSettings:
    """The settings scenario ``scenario`` asks for (what the controls start from)."""
    return load_scenario(scenario).settings


def make_loop_factory() -> Callable[[str], ClosedLoop]:
    """``factory(name)`` builds a :class:`ClosedLoop` for the built-in scenario (or TOML file) ``name``."""

    def factory(name: str) -> ClosedLoop:
        return ClosedLoop(load_scenario(name))

    return factory
