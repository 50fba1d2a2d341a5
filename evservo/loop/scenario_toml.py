"""Scenario files in TOML (schema: ``docs/scenarios.md``), read with the standard ``tomllib``.

A file's keys and tables change the defaults (or the built-in it ``extends``) through
:func:`evservo.loop.overrides.replace_paths`, the one way a scenario is changed from outside.
Every key is checked: an unknown key, a wrong type or an impossible value is a ``ValueError``
naming the key by its path in the file, e.g.
``scenario.robots[0].segments[2].speed_m_s must be >= 0 (m/s), got -0.1``.
"""

from __future__ import annotations

import dataclasses
import difflib
from pathlib import Path

try:
    import tomllib
except ModuleNotFoundError:  # Python < 3.11
    import tomli as tomllib  # type: ignore[no-redef]

from ..pipeline.config import PipelineConfig
from ..pipeline.tracker_config import TrackerConfig
from ..world.paths import SEGMENT_KINDS, RobotPath
from .builtin_scenarios import BUILTIN, builtin
from .overrides import follow_source, replace_paths
from .scenario import Scenario
from .settings import LoopSettings

ROOT = "scenario"
SCENARIO_KEYS = (
    "name",
    "description",
    "duration_s",
    "seed",
    "target_robot",
    "dvs_rate_hz",
    "camera_start_xy_m",
    "robot_top",
    "renderer",
)
"""Top-level keys that are :class:`Scenario` fields."""
SETTINGS_KEYS = (
    "mode",
    "source",
    "forced_stage",
    "lambda_per_s",
    "lambda_classical_per_s",
    "feedforward",
    "rotation_rule",
    "axis_confidence_min",
    "robot_speed_scale",
    "render_rgb",
    "feedforward_smoothing_s",
    "estimator",
)
"""Top-level keys that are :class:`LoopSettings` fields (the run's starting tunables)."""
SETTINGS_TABLES = ("stages", "arm", "classical", "estimator_events", "estimator_frames")
"""Tables that are :class:`LoopSettings` fields (besides ``pipeline``); a table changes only the keys it names."""
SCALAR_KEYS = SCENARIO_KEYS + SETTINGS_KEYS
SCENARIO_TABLES = ("sensor", "dvs_sampling", "frame_camera", "arm_drive")
"""Tables that are :class:`Scenario` fields (frozen configs; a table changes only the keys it names)."""
PIPELINE_PARTS = ("filter", "classify", "histogram", "cluster", "feature", "tracker")
ROBOT_KEYS = ("start_x_m", "start_y_m", "start_yaw_deg", "segments")


def _located(where: str, owner: str, fn, *args, **kwargs):
    """Call ``fn``; rewrite a ValueError's ``Owner.`` prefix (or prepend) with the TOML path ``where``."""
    try:
        return fn(*args, **kwargs)
    except ValueError as exc:
        msg = str(exc)
        if msg.startswith(owner + "."):
            raise ValueError(where + "." + msg[len(owner) + 1 :]) from None
        raise ValueError(f"{where}: {msg}") from None
    except TypeError as exc:
        raise ValueError(f"{where}: {exc}") from None


def _unknown(table: dict, known, where: str) -> None:
    """A key of ``table`` that is not in ``known``: an error naming it, the likely key meant (a typo) or else
    every key of ``where``."""
    for key in table:
        if key not in known:
            close = difflib.get_close_matches(str(key), [str(k) for k in known], n=1, cutoff=0.75)
            if close:
                raise ValueError(
                    f"{where}.{key} is not a known key; did you mean {where}.{close[0]}? (docs/scenarios.md)"
                )
            raise ValueError(f"{where}.{key} is not a known key; the keys of {where} are {sorted(known)}")


def _coerce(value, like, where: str):
    """Check ``value`` against the type of the default ``like``; ints are accepted for floats."""
    if like is None or isinstance(like, str) and isinstance(value, str):
        return value
    if isinstance(like, bool):
        if not isinstance(value, bool):
            raise ValueError(f"{where} must be true or false, got {value!r}")
        return value
    if isinstance(like, int):
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError(f"{where} must be an integer, got {value!r}")
        return value
    if isinstance(like, float):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"{where} must be a number, got {value!r}")
        try:
            return float(value)
        except OverflowError:  # an integer of hundreds of digits
            raise ValueError(f"{where} must be a number of at most about 1.8e308, got an integer that large") from None
    if isinstance(like, str):
        raise ValueError(f"{where} must be a string, got {value!r}")
    return value


def _config(base, table, where: str, exclude=()):
    """``base`` with the keys of ``table`` set (:func:`replace_paths`), every key checked and errors located."""
    if not isinstance(table, dict):
        raise ValueError(f"{where} must be a table, got {table!r}")
    names = [f.name for f in dataclasses.fields(base) if f.name not in exclude]
    _unknown(table, names, where)
    kwargs = {k: _coerce(v, getattr(base, k), f"{where}.{k}") for k, v in table.items()}
    return _located(where, type(base).__name__, replace_paths, base, kwargs)


def _segment(table, where: str):
    if not isinstance(table, dict):
        raise ValueError(f'{where} must be a table like {{ kind = "wait", duration_s = 1.0 }}, got {table!r}')
    kind = table.get("kind")
    if not isinstance(kind, str) or kind not in SEGMENT_KINDS:
        raise ValueError(f"{where}.kind must be one of {sorted(SEGMENT_KINDS)}, got {kind!r}")
    cls = SEGMENT_KINDS[kind]
    fields = {f.name: f for f in dataclasses.fields(cls)}
    rest = {k: v for k, v in table.items() if k != "kind"}
    _unknown(rest, fields, where)
    required = [n for n, f in fields.items() if f.default is dataclasses.MISSING]
    for name in required:
        if name not in rest:
            raise ValueError(f"{where}.{name} is missing: a {kind} segment needs {required}")
    kwargs = {k: _coerce(v, 0.0, f"{where}.{k}") for k, v in rest.items()}
    return _located(where, cls.__name__, cls, **kwargs)


def _robot(table, where: str) -> RobotPath:
    if not isinstance(table, dict):
        raise ValueError(f"{where} must be a table ([[scenario.robots]]), got {table!r}")
    _unknown(table, ROBOT_KEYS, where)
    for name in ("start_x_m", "start_y_m"):
        if name not in table:
            raise ValueError(f"{where}.{name} is missing (the robot's start position, world frame, m)")
    segs = table.get("segments", [])
    if not isinstance(segs, list):
        raise ValueError(f"{where}.segments must be an array of tables, got {segs!r}")
    segments = tuple(_segment(s, f"{where}.segments[{i}]") for i, s in enumerate(segs))
    kwargs = {
        k: _coerce(table[k], 0.0, f"{where}.{k}") for k in ("start_x_m", "start_y_m", "start_yaw_deg") if k in table
    }
    return _located(where, "RobotPath", RobotPath, segments=segments, **kwargs)


def _pipeline(base: PipelineConfig, table, where: str) -> PipelineConfig:
    if not isinstance(table, dict):
        raise ValueError(f"{where} must be a table, got {table!r}")
    _unknown(table, PIPELINE_PARTS, where)
    parts = {k: _config(getattr(base, k) or _PART_DEFAULTS[k](), v, f"{where}.{k}") for k, v in table.items()}
    return _located(where, "PipelineConfig", replace_paths, base, parts)


_PART_DEFAULTS = {"tracker": TrackerConfig}
"""Parts that are off (None) by default: a table turns them on with their defaults and its keys."""


def scenario_from_dict(data: dict, source: str = "<dict>") -> Scenario:
    """Build a :class:`Scenario` from parsed TOML (``{"scenario": {...}}``); ``source`` names it in errors."""
    _unknown(data, (ROOT,), "the file")
    if ROOT not in data:
        raise ValueError(f"{source}: a scenario file needs a [scenario] table (see docs/scenarios.md)")
    if not isinstance(data[ROOT], dict):
        raise ValueError(f"{source}: [scenario] must be a table of keys (see docs/scenarios.md), got {data[ROOT]!r}")
    table = dict(data[ROOT])
    _unknown(table, SCALAR_KEYS + ("extends", "robots", "pipeline") + SETTINGS_TABLES + SCENARIO_TABLES, ROOT)
    extends = table.pop("extends", None)
    if extends is not None and (not isinstance(extends, str) or extends not in BUILTIN):
        raise ValueError(f"{ROOT}.extends must name a built-in scenario {sorted(BUILTIN)}, got {extends!r}")
    base = builtin(extends) if extends else None
    if base is None:
        for name in ("name", "duration_s", "robots"):
            if name not in table:
                raise ValueError(f"{ROOT}.{name} is missing (required unless {ROOT}.extends names a built-in)")
    like = {
        "name": "",
        "description": "",
        "duration_s": 0.0,
        "mode": "",
        "source": "",
        "seed": 0,
        "forced_stage": None,
        "target_robot": 0,
        "lambda_per_s": 0.0,
        "lambda_classical_per_s": 0.0,
        "dvs_rate_hz": 0.0,
        "feedforward": False,
        "rotation_rule": "",
        "axis_confidence_min": 0.0,
        "robot_speed_scale": 0.0,
        "render_rgb": False,
        "feedforward_smoothing_s": 0.0,
        "estimator": "",
        "camera_start_xy_m": None,
        "robot_top": "",
        "renderer": "",
    }
    changes = {k: _coerce(table[k], like[k], f"{ROOT}.{k}") for k in SCENARIO_KEYS if k in table}
    tunables = {k: _coerce(table[k], like[k], f"{ROOT}.{k}") for k in SETTINGS_KEYS if k in table}
    if "camera_start_xy_m" in table:
        xy = table["camera_start_xy_m"]
        if not (isinstance(xy, list) and len(xy) == 2):
            raise ValueError(f"{ROOT}.camera_start_xy_m must be an array [x_m, y_m], got {xy!r}")
        changes["camera_start_xy_m"] = tuple(
            _coerce(v, 0.0, f"{ROOT}.camera_start_xy_m[{i}]") for i, v in enumerate(xy)
        )
    if "robots" in table:
        robots = table["robots"]
        if not isinstance(robots, list) or not robots:
            raise ValueError(f"{ROOT}.robots must be a non-empty array of tables ([[scenario.robots]])")
        changes["robots"] = tuple(_robot(r, f"{ROOT}.robots[{i}]") for i, r in enumerate(robots))
    settings = base.settings if base else LoopSettings()
    defaults = Scenario("defaults", (RobotPath(0.6, 0.0),), duration_s=1.0)
    for name in SCENARIO_TABLES:
        if name in table:
            changes[name] = _config(getattr(base or defaults, name), table[name], f"{ROOT}.{name}")
    if "pipeline" in table:
        tunables["pipeline"] = _pipeline(settings.pipeline, table["pipeline"], f"{ROOT}.pipeline")
    if isinstance(table.get("stages"), dict) and "mode" in table["stages"]:
        raise ValueError(f"{ROOT}.stages.mode is not a key: set {ROOT}.mode instead")
    for name in SETTINGS_TABLES:
        if name in table:
            tunables[name] = _config(getattr(settings, name), table[name], f"{ROOT}.{name}")
    if tunables:
        changes["settings"] = _located(ROOT, "LoopSettings", replace_paths, settings, tunables)
    if base is not None:
        out = _located(ROOT, "Scenario", replace_paths, base, changes)
    else:
        out = _located(ROOT, "Scenario", Scenario, **changes)
    return follow_source(base or defaults, out, lambda_given="lambda_per_s" in table)


MAX_TOML_BYTES = 1 << 20
"""Largest scenario file read (bytes). The built-ins written out are under 2 KB; a megabyte is a
mistake (a recording or a log given by accident), not a scenario."""


def _read_text(path: Path) -> str:
    """The file's text, with every way of failing named (missing, a folder, too big, not UTF-8)."""
    if path.is_dir():
        raise ValueError(f"scenario file {path} is a folder, not a file; give the path of a .toml file in it")
    if not path.is_file():
        raise ValueError(f"scenario file {path} does not exist; give a built-in name {sorted(BUILTIN)} or a .toml path")
    try:
        size = path.stat().st_size
        if size > MAX_TOML_BYTES:
            raise ValueError(
                f"scenario file {path} is {size:,} bytes, more than {MAX_TOML_BYTES:,}; is it really a scenario?"
            )
        return path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise ValueError(
            f"{path}: not UTF-8 text (byte {exc.start} is 0x{exc.object[exc.start]:02x}); save the file as UTF-8"
        ) from None
    except OSError as exc:
        raise ValueError(f"scenario file {path} cannot be read: {exc.strerror or exc}") from None


def scenario_from_text(text: str, source: str = "<text>") -> Scenario:
    """Parse scenario TOML ``text``; errors start with ``source`` (a file's path or name) and name the line
    (malformed TOML) or the key (a wrong key or value)."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{source}: not valid TOML: {exc}; fix the file there (schema: docs/scenarios.md)") from None
    except RecursionError:  # tomllib recurses once per level of nested arrays and inline tables
        raise ValueError(f"{source}: not a scenario: its arrays or tables nest too deeply to parse") from None
    try:
        return scenario_from_dict(data, source)
    except ValueError as exc:
        msg = str(exc)
        raise ValueError(msg if msg.startswith(source) else f"{source}: {msg}") from None


def load_toml(path: Path | str) -> Scenario:
    """Read a scenario file; errors name the file and the key."""
    path = Path(path)
    return scenario_from_text(_read_text(path), str(path))


def load_scenario(name_or_path: str | Path) -> Scenario:
    """A built-in by name (:data:`~evservo.loop.builtin_scenarios.BUILTIN`), or a TOML scenario file
    (a path ending in ``.toml``)."""
    if str(name_or_path) in BUILTIN:
        return builtin(str(name_or_path))
    path = Path(name_or_path)
    if path.suffix == ".toml":
        return load_toml(path)
    return builtin(str(name_or_path))
