"""Grid keys → a resolved :class:`~evservo.loop.Scenario`, generically over the scenario's dataclasses.

A key resolves, first match wins:

1. ``speed_m_s``: :meth:`Scenario.with_speed <evservo.loop.Scenario.with_speed>` (the tracked robot's
   top speed, m/s; every robot's speeds scale alike), applied last; the run's summary reports it as given.
2. An argument of the built-in scenario's factory other than ``speed_m_s`` (e.g. ``accel_m_s2`` of
   :func:`evservo.loop.sudden_start`): the factory is called with it.
3. ``scenario.PATH`` or ``settings.PATH``: a path from the Scenario or from its LoopSettings.
4. A :class:`Scenario` field or a dotted path from one (``sensor.threshold_on``, ``dvs_rate_hz``,
   ``robots.0.start_x_m``: a number indexes a tuple).
5. A :class:`~evservo.loop.LoopSettings` field or a dotted path from one (``mode``, ``lambda_per_s``,
   ``pipeline.classify.tau1_us``, ``stages.lost_hold_s``).

Keys 3–5 are scenario keys as every override names them (:func:`evservo.loop.overrides.scenario_path`;
a name that is a field of both the Scenario and its settings is refused as ambiguous: say
``scenario.`` or ``settings.``), applied by :func:`evservo.loop.overrides.replace_paths`, the one
way a scenario is changed from outside. Nothing here names a particular field: new fields of these
dataclasses are grid keys as soon as they exist. Values are checked by the dataclasses' own
``__post_init__``: all changes to one dataclass go into one ``dataclasses.replace`` (so ``tau1_us``
and ``tau2_us`` may move together), and an error names the grid keys it came from.
"""

from __future__ import annotations

import difflib
import inspect
import json
from dataclasses import fields, is_dataclass

from ..loop import BUILTIN, Scenario, load_scenario
from ..loop.overrides import SPEED_KEY, coerce, replace_paths, scenario_path


def _walk(obj, path: tuple[str, ...], key: str) -> None:
    """Check that ``path`` leads from ``obj`` to a value (not a table of parameters)."""
    for i, part in enumerate(path):
        where = ".".join(path[:i]) or type(obj).__name__
        if is_dataclass(obj):
            names = [f.name for f in fields(obj)]
            if part not in names:
                raise ValueError(
                    f"grid key {key!r}: {where} ({type(obj).__name__}) has no field {part!r}; its fields are {names}"
                )
            obj = getattr(obj, part)
        elif isinstance(obj, tuple) and part.isdigit() and int(part) < len(obj):
            obj = obj[int(part)]
        elif isinstance(obj, tuple):
            raise ValueError(
                f"grid key {key!r}: {where} holds {len(obj)} item(s); {part!r} is not an index 0..{len(obj) - 1}"
            )
        else:
            raise ValueError(f"grid key {key!r}: {where} is {type(obj).__name__} {obj!r}, it has no part {part!r}")
    if is_dataclass(obj):
        raise ValueError(
            f"grid key {key!r} is a table of parameters ({type(obj).__name__}); give one of its fields, "
            f"e.g. {key}.{fields(obj)[0].name}"
        )


def _leaf_paths(obj, prefix: str = "") -> list[str]:
    out = []
    for f in fields(obj):
        value = getattr(obj, f.name)
        out += _leaf_paths(value, f"{prefix}{f.name}.") if is_dataclass(value) else [prefix + f.name]
    return out


class ScenarioSource:
    """The grid's base scenario (a built-in name, a TOML path, or a Scenario) and what its keys mean.
    Only a built-in given by name has factory arguments."""

    def __init__(self, base) -> None:
        given = isinstance(base, Scenario)
        self.name = base.name if given else str(base)
        self.factory = None if given else BUILTIN.get(self.name)
        params = inspect.signature(self.factory).parameters if self.factory else {}
        self.factory_args = tuple(p for p in params if p != SPEED_KEY)
        self._factory_defaults = {p: params[p].default for p in self.factory_args}
        self.default = base if given else self.factory() if self.factory else load_scenario(self.name)
        self._bases: dict[str, Scenario] = {}

    def known_keys(self) -> list[str]:
        """Every key this base knows, for error messages: speed, factory arguments, leaf paths."""
        return [SPEED_KEY, *self.factory_args, *_leaf_paths(self.default), *_leaf_paths(self.default.settings)]

    def resolve(self, key: str) -> tuple[str, tuple[str, ...]]:
        """``("speed" | "factory" | "field", path from the Scenario)`` for ``key``, or a ValueError
        naming the key, what it could be and the nearest known key."""
        if not isinstance(key, str) or not key:
            raise ValueError(f"grid key {key!r} must be a non-empty string")
        if key == SPEED_KEY:
            return "speed", ()
        if key in self.factory_args:
            return "factory", ()
        try:
            path = scenario_path(self.default, key)
        except ValueError as exc:
            raise ValueError(f"grid {exc}") from None
        if path is None:
            near = difflib.get_close_matches(key, self.known_keys(), n=1)
            hint = f"; did you mean {near[0]!r}?" if near else ""
            args = f", the factory's arguments {list(self.factory_args)}" if self.factory_args else ""
            raise ValueError(
                f"grid key {key!r} is not a key of scenario {self.name!r}: give {SPEED_KEY}{args}, a Scenario or "
                f"LoopSettings field, or a dotted path into one (e.g. pipeline.classify.tau1_us){hint}"
            )
        _walk(self.default, path, key)
        return "field", path

    def _base(self, factory_kwargs: dict) -> Scenario:
        if not factory_kwargs:
            return self.default
        token = json.dumps(factory_kwargs, sort_keys=True)
        if token not in self._bases:
            given = ", ".join(f"{k} = {v!r}" for k, v in factory_kwargs.items())
            try:
                self._bases[token] = self.factory(**factory_kwargs)
            except (ValueError, TypeError) as exc:
                raise ValueError(f"grid key {given}: {exc}") from None
        return self._bases[token]

    def build(self, values: dict, duration_s: float | None = None, seed: int | None = None):
        """The resolved Scenario for one grid point (``values``: key → value) and the speed label
        (m/s, None without ``speed_m_s``) that :func:`evservo.runs.run_scenario` reports."""
        factory_kwargs, paths, names, speed = {}, {}, {}, None
        for key, value in values.items():
            kind, path = self.resolve(key)
            if kind == "speed":
                speed = value
            elif kind == "factory":
                factory_kwargs[key] = coerce(value, self._factory_defaults[key])
            else:
                paths[".".join(path)], names[".".join(path)] = value, key
        for name, value in (("duration_s", duration_s), ("seed", seed)):
            if value is not None:
                paths[name] = value
        scenario = replace_paths(self._base(factory_kwargs), paths, what="grid key", names=names)
        if speed is not None:
            try:
                scenario = scenario.with_speed(coerce(speed, 0.0))
            except ValueError as exc:
                raise ValueError(f"grid key {SPEED_KEY} = {speed!r}: {exc}") from None
            speed = float(speed)
        return scenario, speed
