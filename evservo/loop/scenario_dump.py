"""Scenario → TOML text, the writer beside the loader (:mod:`evservo.loop.scenario_toml`), through ``tomli_w``.

:func:`scenario_to_toml` writes every field of a :class:`~evservo.loop.Scenario` and of its
:class:`~evservo.loop.LoopSettings` under the loader's own keys (schema: ``docs/scenarios.md``), none
left to a default and no ``extends``: the text stands alone, and
``scenario_from_text(scenario_to_toml(s)) == s`` (tests/loop/test_scenario_dump.py, for every built-in
and for changed settings). Units are the fields' own, which are the command line's: τ, ε and every
pipeline time in µs, durations in s, distances in m, rates in Hz, gains in 1/s, angles in degrees.

Left out, because TOML has no null: a field whose value is None (a free ``forced_stage``, the home
``camera_start_xy_m``, a tracker that does not run, …). Each such field's default is None, so the loader
gives it back. The pipeline's ``sensor_size`` is not written either: the closed loop's event camera is
always the DVS128 (a scenario with another size is refused with a ``ValueError``).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import tomli_w

from ..events import DVS128
from ..world.paths import SEGMENT_KINDS
from .scenario import Scenario
from .scenario_toml import PIPELINE_PARTS, ROOT, SCENARIO_KEYS, SCENARIO_TABLES, SETTINGS_KEYS, SETTINGS_TABLES

HEADER = (
    "# An evservo scenario (schema: docs/scenarios.md). Run it headless with\n"
    "#   evservo run FILE.toml   (or evservo run --config FILE.toml)\n"
    "# Units as on the command line: times of the event pipeline in µs (tau1_us, eps_us, …), durations in s,\n"
    "# distances in m, rates in Hz, gains in 1/s, angles in degrees.\n"
)
"""The comment the text starts with (tomli_w writes no comments)."""

_KIND_OF = {cls: name for name, cls in SEGMENT_KINDS.items()}


def _value(value, like, where: str):
    """``value`` as TOML takes it: tuples as arrays, numpy scalars as Python ones, a whole float in an
    integer field (``like`` its default) as an integer (the loader asks integer fields for integers)."""
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, (tuple, list)):
        return [_value(v, None, f"{where}[{i}]") for i, v in enumerate(value)]
    if isinstance(value, float) and not math.isfinite(value):
        raise ValueError(f"{where} is {value!r}; a scenario file holds finite numbers only")
    if isinstance(like, int) and not isinstance(like, bool) and isinstance(value, float) and value.is_integer():
        return int(value)
    if not isinstance(value, (bool, int, float, str)):
        raise ValueError(f"{where} is a {type(value).__name__}, which a scenario file cannot hold")
    return value


def _default(f: dataclasses.Field):
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return None


def _table(obj, where: str, exclude=()) -> dict:
    """Every field of the frozen dataclass ``obj`` but those in ``exclude`` and those that are None."""
    return {
        f.name: _value(getattr(obj, f.name), _default(f), f"{where}.{f.name}")
        for f in dataclasses.fields(obj)
        if f.name not in exclude and getattr(obj, f.name) is not None
    }


def _robot(path, where: str) -> dict:
    out = _table(path, where, exclude=("segments",))
    out["segments"] = [
        {"kind": _KIND_OF[type(seg)], **_table(seg, f"{where}.segments[{i}]")} for i, seg in enumerate(path.segments)
    ]
    return out


def scenario_dict(scenario: Scenario) -> dict:
    """The parsed-TOML form of ``scenario`` (``{"scenario": {...}}``), what :func:`scenario_to_toml` writes."""
    if not isinstance(scenario, Scenario):
        raise ValueError(f"scenario_to_toml needs a Scenario, got {type(scenario).__name__}")
    s = scenario.settings
    if s.pipeline.sensor_size != DVS128:
        raise ValueError(
            f"settings.pipeline.sensor_size is {s.pipeline.sensor_size}; a scenario file is for the simulated "
            f"DVS128 ({DVS128.width}×{DVS128.height})"
        )
    out: dict = {}
    for owner, keys in ((scenario, SCENARIO_KEYS), (s, SETTINGS_KEYS)):
        fields = {f.name: f for f in dataclasses.fields(owner)}
        for key in keys:
            if getattr(owner, key) is not None:
                out[key] = _value(getattr(owner, key), _default(fields[key]), f"{ROOT}.{key}")
    out["robots"] = [_robot(r, f"{ROOT}.robots[{i}]") for i, r in enumerate(scenario.robots)]
    for name in SCENARIO_TABLES:
        out[name] = _table(getattr(scenario, name), f"{ROOT}.{name}")
    pipeline = {
        part: _table(getattr(s.pipeline, part), f"{ROOT}.pipeline.{part}")
        for part in PIPELINE_PARTS
        if getattr(s.pipeline, part) is not None
    }
    out["pipeline"] = pipeline
    for name in SETTINGS_TABLES:
        out[name] = _table(getattr(s, name), f"{ROOT}.{name}")
    return {ROOT: out}


def scenario_to_toml(scenario: Scenario) -> str:
    """``scenario`` as the text of a scenario file (module docstring); ValueError for what a file cannot hold."""
    return HEADER + "\n" + tomli_w.dumps(scenario_dict(scenario))
