"""A sweep's grid: a base scenario, lists of values for any key, and seeds (schema in ``docs/sweeps.md``).

    scenario = "sudden-start"      # a built-in name or a scenario TOML path (relative to this file)
    duration_s = 1.0               # optional: simulated seconds of every run (default: the scenario's)
    seeds = [0, 1]                 # optional: every grid point runs once per seed (default: the scenario's seed)
    [fixed]                        # optional: one value for every run
    lambda_classical_per_s = 20.0
    [grid]                         # every combination of these lists is one run per seed
    mode = ["events", "classical"]
    speed_m_s = [0.2, 0.4]
    pipeline.classify.tau1_us = [20_000, 50_000]   # dotted keys (a TOML nested table is the same)

:class:`Grid` holds it; :meth:`Grid.points` expands it, in order: the first key varies slowest, the
seeds fastest. What a key means is :mod:`evservo.runs.resolve`'s job; this module checks the shape.
"""

from __future__ import annotations

import itertools
import json
from dataclasses import dataclass, field
from pathlib import Path

try:
    import tomllib
except ModuleNotFoundError:  # Python < 3.11
    import tomli as tomllib  # type: ignore[no-redef]

TOP_KEYS = ("scenario", "duration_s", "seeds", "fixed", "grid")
"""The keys a grid file may hold at its top level."""


def _same(a, b) -> bool:
    """Values a grid cannot tell apart (20 and 20.0; lists by content)."""
    return json.dumps(a, sort_keys=True, default=str) == json.dumps(b, sort_keys=True, default=str) or (
        all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in (a, b)) and a == b
    )


@dataclass(frozen=True)
class Grid:
    """A sweep: ``scenario`` (a built-in name, a scenario TOML path, or from Python a
    :class:`~evservo.loop.Scenario` itself), ``axes`` (key → the values it takes, in order),
    ``seeds`` (None: the scenario's own), ``duration_s`` (simulated s, None: the scenario's) and
    ``fixed`` (key → one value for every run). Keys resolve as
    :meth:`evservo.runs.resolve.ScenarioSource.resolve` says."""

    scenario: object
    axes: dict = field(default_factory=dict)
    seeds: tuple[int, ...] | None = None
    duration_s: float | None = None
    fixed: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        from ..loop.scenario import Scenario

        if not (isinstance(self.scenario, str) and self.scenario) and not isinstance(self.scenario, Scenario):
            raise ValueError(f"grid: scenario must be a built-in name or a .toml path, got {self.scenario!r}")
        for name in ("axes", "fixed"):
            if not isinstance(getattr(self, name), dict):
                raise ValueError(f"grid: {name} must be a table of key → values, got {getattr(self, name)!r}")
        object.__setattr__(self, "axes", {k: tuple(v) if isinstance(v, list) else v for k, v in self.axes.items()})
        for key, values in self.axes.items():
            if key in ("seed", "seeds"):
                raise ValueError(f"grid key {key!r}: give the seeds as the top-level list seeds = [0, 1, ...]")
            if not isinstance(values, tuple):
                raise ValueError(f"grid key {key!r} must be a list of values, got {values!r}")
            if not values:
                raise ValueError(f"grid key {key!r} has an empty list; give at least one value")
            for i, a in enumerate(values):
                if any(_same(a, b) for b in values[:i]):
                    raise ValueError(f"grid key {key!r} lists the value {a!r} twice; each value once")
        for key in self.fixed:
            if key in ("seed", "seeds"):
                raise ValueError(f"fixed key {key!r}: give the seeds as the top-level list seeds = [0, 1, ...]")
            if key in self.axes:
                raise ValueError(f"key {key!r} is both in [fixed] and in [grid]; keep one")
        if "duration_s" in self.axes or "duration_s" in self.fixed:
            if self.duration_s is not None:
                raise ValueError("duration_s is given at the top level and in [grid] or [fixed]; keep one")
        if self.duration_s is not None:
            d = self.duration_s
            if isinstance(d, bool) or not isinstance(d, (int, float)) or not d > 0:
                raise ValueError(f"grid: duration_s must be a number > 0 (simulated s), got {d!r}")
        if self.seeds is not None:
            seeds = tuple(self.seeds) if isinstance(self.seeds, (list, tuple)) else self.seeds
            if not isinstance(seeds, tuple) or not seeds:
                raise ValueError(f"grid: seeds must be a non-empty list of integers >= 0, got {self.seeds!r}")
            for s in seeds:
                if isinstance(s, bool) or not isinstance(s, int) or s < 0:
                    raise ValueError(f"grid: seeds must hold integers >= 0, got {s!r}")
            if len(set(seeds)) != len(seeds):
                raise ValueError(f"grid: seeds lists a seed twice: {list(seeds)}")
            object.__setattr__(self, "seeds", seeds)

    @property
    def keys(self) -> tuple[str, ...]:
        """The keys that vary, in the file's order."""
        return tuple(self.axes)

    def points(self) -> list[dict]:
        """Every combination of the axes' values, each with the fixed keys: key → value dicts, first
        key slowest. Seeds are left to the caller (``seeds`` None: the scenario's own)."""
        combos = itertools.product(*self.axes.values()) if self.axes else [()]
        return [{**self.fixed, **dict(zip(self.axes, combo))} for combo in combos]


def _flatten(table: dict, where: str, leaf_is_list: bool, prefix: str = "") -> dict:
    """``{"pipeline": {"classify": {"tau1_us": [...]}}}`` → ``{"pipeline.classify.tau1_us": [...]}``."""
    out = {}
    for key, value in table.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(_flatten(value, where, leaf_is_list, name + "."))
        elif leaf_is_list and not isinstance(value, list):
            raise ValueError(f"[{where}] {name} must be a list of values, got {value!r}; put one value in [fixed]")
        else:
            out[name] = value
    return out


def grid_from_dict(data: dict, base_dir: Path | str = ".") -> Grid:
    """A :class:`Grid` from parsed TOML; a relative scenario path is taken from ``base_dir``."""
    unknown = [k for k in data if k not in TOP_KEYS]
    if unknown:
        raise ValueError(f"grid file: unknown key {unknown[0]!r}; the top-level keys are {list(TOP_KEYS)}")
    if "scenario" not in data:
        raise ValueError('grid file: scenario is missing: give a built-in name or a .toml path (scenario = "...")')
    scenario = data["scenario"]
    if isinstance(scenario, str) and scenario.endswith(".toml") and not Path(scenario).is_absolute():
        scenario = str(Path(base_dir) / scenario)
    for name in ("grid", "fixed"):
        if name in data and not isinstance(data[name], dict):
            raise ValueError(f"grid file: [{name}] must be a table, got {data[name]!r}")
    return Grid(
        scenario=scenario,
        axes=_flatten(data.get("grid", {}), "grid", leaf_is_list=True),
        seeds=data.get("seeds"),
        duration_s=data.get("duration_s"),
        fixed=_flatten(data.get("fixed", {}), "fixed", leaf_is_list=False),
    )


def load_grid(path: Path | str) -> Grid:
    """Read a grid file (TOML); errors name the file."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"grid file {path} does not exist; give a .toml grid (docs/sweeps.md)")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{path}: not valid TOML: {exc}") from None
    try:
        return grid_from_dict(data, path.parent)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None
