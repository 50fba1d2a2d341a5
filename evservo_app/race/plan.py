"""What the next loop is built with beyond its scenario's name (a latency budget, a race pair), and the
loop factory that honours it: one :class:`~evservo.loop.ClosedLoop`, or a
:class:`~evservo_app.race.loop.RaceLoop` of two."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from evservo.loop import ClosedLoop, Scenario, load_scenario

from .budget import LatencyBudget, apply_budget
from .loop import RACE_PAIRS, RaceLoop


@dataclass(frozen=True)
class LoopPlan:
    """What the next loop is built with beyond its scenario's name: ``budget`` (the latency budget
    panel's frame camera and DVS rate; None: the scenario's own) and ``race`` (a
    :data:`~evservo_app.race.loop.RACE_PAIRS` name: two arms; None: one)."""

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


def build_loop(name: str, plan: LoopPlan = LoopPlan(), scenario_of: Callable[[str], Scenario] = load_scenario):
    """A :class:`ClosedLoop` (or, with ``plan.race``, a :class:`RaceLoop`) for scenario ``name``, found by
    ``scenario_of`` (default: a built-in or a TOML path; the app adds the files it loaded)."""
    scenario = apply_budget(scenario_of(name), plan.budget)
    if plan.race is None:
        return ClosedLoop(scenario)
    return RaceLoop(ClosedLoop, scenario, RACE_PAIRS[plan.race], scenario.settings, plan.race)


def make_loop_factory(
    plan_of: Callable[[], LoopPlan] = LoopPlan, scenario_of: Callable[[str], Scenario] = load_scenario
) -> Callable[[str], ClosedLoop]:
    """``factory(name)`` builds the loop for the scenario ``name`` (``scenario_of``: a built-in or TOML file by
    default) with the plan ``plan_of()`` returns at that moment."""

    def factory(name: str):
        return build_loop(name, plan_of(), scenario_of)

    return factory
