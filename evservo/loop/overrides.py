"""Changing a scenario from outside, by dotted path: the one way every caller does it.

:func:`replace_paths` sets fields along dotted paths of nested frozen dataclasses
(``"pipeline.classify.tau1_us"``; a number indexes a tuple: ``"robots.0.start_x_m"``) with one
:func:`dataclasses.replace` per object it changes, so each object's ``__post_init__`` checks all of
its new values at once (τ1 and τ2 may move together). :func:`override_scenario` adds what a key of a
scenario means (:func:`scenario_path`: a :class:`~evservo.loop.Scenario` field, a
:class:`~evservo.loop.LoopSettings` field, either with its ``scenario.`` or ``settings.`` prefix, and
:data:`SPEED_KEY`, the tracked robot's top speed).

The callers: :meth:`Scenario.with_overrides <evservo.loop.Scenario.with_overrides>` (the command
line's flags), the sweep's grid keys (:mod:`evservo.runs.resolve`), the tables of scenario files
(:mod:`evservo.loop.scenario_toml`) and the app's controls (``evservo_app.settings_map``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import fields, replace
from typing import Any

SPEED_KEY = "speed_m_s"
"""Not a field: the tracked robot's top speed (m/s); every robot's speeds scale by the same factor."""
ROOTS = {"scenario": (), "settings": ("settings",)}
"""Explicit prefixes of a scenario key and the path they stand for."""


def coerce(value: Any, old: Any) -> Any:
    """TOML's lists become tuples; an integer for a float field becomes a float (20 → 20.0)."""
    if isinstance(value, list):
        value = tuple(coerce(v, None) for v in value)
    if isinstance(old, float) and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    return value


def _tree(values: Mapping[str, Any], names: Mapping[str, str], what: str) -> dict:
    """Dotted paths → a nested dict of parts (leaves: ``(path, value)``); overlapping paths refused."""
    tree: dict = {}
    for path, value in values.items():
        parts = path.split(".")
        node = tree
        for part in parts[:-1]:
            node = node.setdefault(part, {})
            if isinstance(node, tuple):
                first = names.get(node[0], node[0])
                raise ValueError(f"{what}s {first!r} and {names.get(path, path)!r} overlap; keep one")
        if parts[-1] in node:
            other = node[parts[-1]]
            first = other[0] if isinstance(other, tuple) else next(iter(_leaves(other)))[0]
            raise ValueError(f"{what}s {names.get(path, path)!r} and {names.get(first, first)!r} overlap; keep one")
        node[parts[-1]] = (path, value)
    return tree


def _leaves(node):
    if isinstance(node, tuple):
        yield node
        return
    for sub in node.values():
        yield from _leaves(sub)


def _apply(obj, tree: dict, names: Mapping[str, str], what: str | None):
    changes = {}
    for part, node in tree.items():
        old = obj[int(part)] if isinstance(obj, tuple) else getattr(obj, part)
        changes[part] = coerce(node[1], old) if isinstance(node, tuple) else _apply(old, node, names, what)
    if isinstance(obj, tuple):
        return tuple(changes.get(str(i), v) for i, v in enumerate(obj))
    if what is None:
        return replace(obj, **changes)
    try:
        return replace(obj, **changes)
    except (ValueError, TypeError) as exc:
        given = ", ".join(f"{names.get(path, path)} = {value!r}" for path, value in _leaves(tree))
        raise ValueError(f"{what} {given}: {exc}") from None


def replace_paths(obj, values: Mapping[str, Any], *, what: str | None = None, names: Mapping[str, str] = {}):
    """A copy of the frozen dataclass ``obj`` with each dotted path of ``values`` set to its value
    (module docstring); integers become floats for float fields and lists tuples (:func:`coerce`).

    ``what`` (e.g. ``"grid key"``): an object's failed check is re-raised as a ValueError
    ``"{what} key = value, …: why"`` naming the keys that went into that object (``names``: path →
    the key the user wrote, when they differ); None re-raises the object's own error unchanged.
    """
    return _apply(obj, _tree(values, names, what or "key"), names, what) if values else obj


def replace_path(obj, path: str, value: Any):
    """``replace_paths(obj, {path: value})``."""
    return replace_paths(obj, {path: value})


def scenario_path(scenario, key: str) -> tuple[str, ...] | None:
    """The path from ``scenario`` that scenario key ``key`` names (module docstring), or None when it
    names none; ValueError when it names a field of both the scenario and its settings."""
    parts = tuple(key.split("."))
    scenario_names = {f.name for f in fields(scenario)} - {"settings"}
    settings_names = {f.name for f in fields(scenario.settings)}
    if parts[0] in ROOTS and len(parts) > 1:
        return ROOTS[parts[0]] + parts[1:]
    if parts[0] in scenario_names and parts[0] in settings_names:
        raise ValueError(f"key {key!r} is ambiguous: say scenario.{key} or settings.{key}")
    if parts[0] in scenario_names:
        return parts
    if parts[0] in settings_names:
        return ("settings",) + parts
    return None


def override_scenario(scenario, values: Mapping[str, Any], *, what: str | None = None):
    """``scenario`` with ``values`` (scenario key → value) set, :data:`SPEED_KEY` last (it scales the
    robots' paths as they are then). A key that names nothing is a ValueError naming it. A change of
    source or robot top without a λ carries the source's own gain (:func:`follow_source`)."""
    paths, names, speed = {}, {}, None
    for key, value in values.items():
        if key == SPEED_KEY:
            speed = value
            continue
        path = scenario_path(scenario, key)
        if path is None:
            raise ValueError(f"{what or 'key'} {key!r} is not a field of the Scenario or of its LoopSettings")
        paths[".".join(path)] = value
        names[".".join(path)] = key
    out = replace_paths(scenario, paths, what=what, names=names)
    out = follow_source(scenario, out, lambda_given="settings.lambda_per_s" in paths)
    return out if speed is None else out.with_speed(coerce(speed, 0.0))


def follow_source(before, after, *, lambda_given: bool):
    """Scenario ``after`` (a change of ``before``) at its source's own gain when the change moved stage 2's
    source or the robot's top and gave no λ; else ``after`` as it is. The command line, sweeps and scenario
    files apply changes through this rule, so ``--source tracker`` runs the tracker's gain, not the AVF's
    (:mod:`evservo.loop.gains`)."""
    moved = (after.settings.source, after.robot_top) != (before.settings.source, before.robot_top)
    if lambda_given or not moved:
        return after
    return replace(after, settings=after.settings.with_source(after.settings.source, after.robot_top))
