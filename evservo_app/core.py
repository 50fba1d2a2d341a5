"""The app's link to the headless core: scenarios, their settings, and the loop factory."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from evservo.loop import BUILTIN, ClosedLoop, LoopSettings, load_scenario

from .budget import LatencyBudget, apply_budget
from .race import RACE_PAIRS, RaceLoop


def scenario_names() -> tuple[str, ...]:
    """The built-in scenarios, the paper's sudden start first."""
    return tuple(BUILTIN)


def default_settings(scenario: str) -> LoopSettings:
    """The settings scenario ``scenario`` asks for (what the controls start from)."""
    return load_scenario(scenario).settings


@dataclass(frozen=True)
class LoopPlan:
    """What the next loop is built with beyond its scenario's name: ``budget`` (the latency budget
    panel's frame camera and DVS rate; None: the scenario's own) and ``race`` (a
    :data:`~evservo_app.race.RACE_PAIRS` name: two arms; None: one)."""

    budget: LatencyBudget | None = None
    race: str | None = None

    def __post_init__(self) -> None:
        if self.race is not None and self.race not in RACE_PAIRS:
            raise ValueError(f"race must be one of {tuple(RACE_PAIRS)} or None, got {self.race!r}")


class PlanHolder:
    """The plan the app's factory reads when it builds a loop (the GUI writes it, the sim thread reads it:
    one attribute, replaced whole)."""

    def __init__(self, plan: LoopPlan | None = None) -> None:
        self.plan = plan or LoopPlan()


def build_loop(name: str, plan: LoopPlan = LoopPlan()):
    """A :class:`ClosedLoop` (or, with ``plan.race``, a :class:`RaceLoop`) for scenario ``name``."""
    scenario = apply_budget(load_scenario(name), plan.budget)
    if plan.race is None:
        return ClosedLoop(scenario)
    return RaceLoop(ClosedLoop, scenario, RACE_PAIRS[plan.race], scenario.settings, plan.race)


def make_loop_factory(plan_of: Callable[[], LoopPlan] = LoopPlan) -> Callable[[str], ClosedLoop]:
    """``factory(name)`` builds the loop for the built-in scenario (or TOML file) ``name`` with the plan
    ``plan_of()`` returns at that moment."""

    def factory(name: str):
        return build_loop(name, plan_of())

    return factory
