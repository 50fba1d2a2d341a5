"""A run's identity: a hash of its full resolved configuration and of the package version.

:func:`canonical` turns a (nested, frozen) dataclass into plain JSON data, each dataclass tagged with
its class so that two segment kinds with the same fields stay apart; :func:`run_key` hashes it with
the duration (simulated s), the seed, the speed label the summary reports (m/s) and the installed
package version (:func:`package_version`; a test holds it equal to ``evservo.__version__``). Two
runs with the same key give the same results (the simulation is seeded and deterministic); a
changed value anywhere in the Scenario, its settings or the version changes the key. A field whose
value has no canonical form raises ``TypeError`` naming it, rather than being left out.
"""

from __future__ import annotations

import enum
import hashlib
import importlib.metadata
import json
import math
from dataclasses import fields, is_dataclass
from pathlib import PurePath

import numpy as np

KEY_HEX_DIGITS = 16
"""Length of a run key (hex digits of its SHA-256): 64 bits, no collision in any sweep we can run."""


def package_version() -> str:
    """The installed evservo's version (its distribution metadata; ``"0+unknown"`` when evservo runs
    from a source tree that was never installed)."""
    try:
        return importlib.metadata.version("evservo")
    except importlib.metadata.PackageNotFoundError:
        return "0+unknown"


def canonical(value, where: str = "scenario"):
    """``value`` as JSON-ready data: dataclasses → ``{"__class__": "module.Name", field: ...}``,
    tuples and lists → lists, numpy scalars and arrays → numbers and lists, enums → their class and
    value, paths → strings, non-finite floats → strings."""
    if is_dataclass(value) and not isinstance(value, type):
        out = {"__class__": f"{type(value).__module__}.{type(value).__qualname__}"}
        for f in fields(value):
            out[f.name] = canonical(getattr(value, f.name), f"{where}.{f.name}")
        return out
    if isinstance(value, (list, tuple)):
        return [canonical(v, f"{where}[{i}]") for i, v in enumerate(value)]
    if isinstance(value, dict):
        return {str(k): canonical(v, f"{where}.{k}") for k, v in sorted(value.items(), key=lambda kv: str(kv[0]))}
    if isinstance(value, enum.Enum):
        return {"__enum__": f"{type(value).__module__}.{type(value).__qualname__}", "value": canonical(value.value)}
    if isinstance(value, PurePath):
        return str(value)
    if isinstance(value, np.ndarray):
        return {"__ndarray__": str(value.dtype), "shape": list(value.shape), "data": canonical(value.tolist(), where)}
    if isinstance(value, np.generic):
        value = value.item()
    if value is None or isinstance(value, (bool, int, str)):
        return value
    if isinstance(value, float):
        return value if math.isfinite(value) else repr(value)
    raise TypeError(f"{where} is a {type(value).__name__}, which the run key cannot hash; give it a canonical form")


def run_key(scenario, duration_s: float, seed: int, speed_m_s: float | None, version: str) -> str:
    """The run's key: the first :data:`KEY_HEX_DIGITS` hex digits of the SHA-256 of its configuration."""
    config = {
        "scenario": canonical(scenario),
        "duration_s": canonical(float(duration_s)),
        "seed": int(seed),
        "speed_m_s": None if speed_m_s is None else float(speed_m_s),
        "version": str(version),
    }
    text = json.dumps(config, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:KEY_HEX_DIGITS]
