"""Small helpers the experiments share: ground truth in the image, figures, tables, JSON.

- :func:`robot_centres_px`: every mobile robot's true centre (its top's centre) in the DVS image;
- :data:`TRACE_KEYS`, :func:`load_trace`: the trace the report's sweep-engine runs keep, read back;
- :func:`save_figure`: a matplotlib figure → PNG, written atomically (the project's one saver);
- :func:`cell`, :func:`md_table`: table cells are numbers formatted from the results, so every
  figure in a table can be found again in ``results.json`` (``tests/reproduce/test_reproduce.py`` checks it);
- :func:`jsonable`: numpy scalars and arrays → plain JSON values;
- :func:`shade_stages` (from :mod:`evservo.runs.figures`): stage spans as coloured bands on a time axis.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import numpy as np  # noqa: E402

from ..loop import DVS  # noqa: E402
from ..pipeline.features import POINT_NAMES  # noqa: E402, F401 (re-exported for the sections)
from ..runs.figures import save_figure as _save_figure  # noqa: E402
from ..runs.figures import shade_stages  # noqa: E402, F401 (re-exported for the sections)
from ..world import assets  # noqa: E402
from ..world.cameras import project_points  # noqa: E402

DASH = "–"
TRACE_KEYS = ("time_s", "error_px", "lost", "camera_xyz_m", "stage", "command_speed_m_s")
"""The trace arrays the report's runs keep in its result store (``OUT/runs/traces/``): what the
sections' compact traces and figures are made from."""


def save_figure(fig, path: Path) -> Path:
    """The report's PNG: :func:`evservo.runs.figures.save_figure` at 100 dpi."""
    return _save_figure(fig, path, dpi=100)


def save_run_record(key: str, run: dict, out_dir: Path, trace_dir: Path) -> dict:
    """A run's JSON record (``run`` without its ``trace``, plus ``key`` and ``trace_file``); the trace
    goes to ``out_dir / trace_dir / <key>.npz``, beside the report."""
    path = trace_dir / f"{key}.npz"
    (out_dir / trace_dir).mkdir(parents=True, exist_ok=True)
    np.savez_compressed(out_dir / path, **run["trace"])
    rec = {k: v for k, v in run.items() if k != "trace"}
    rec["key"], rec["trace_file"] = key, str(path)
    return rec


def load_trace(record: dict) -> dict[str, np.ndarray]:
    """The stored trace of a sweep-engine run (its record's ``trace_path``, given by
    :func:`evservo.runs.plans.run_plans`), read whole."""
    with np.load(record["trace_path"]) as tr:
        return {k: tr[k] for k in tr.files}


def robot_top_z_m(loop) -> np.ndarray:
    """World z (m) of each mobile robot's top face (the plane its transitions come from), as the loop takes it."""
    w = loop.world
    return np.array([assets.TABLE_TOP_Z_M + w.robot_top_height_m(i) for i in range(len(w.robot_ids))])


def robot_centres_px(loop, snap, top_z_m: np.ndarray) -> np.ndarray:
    """(R, 2) true centres of the robots in the DVS image (px, x right, y down); NaN behind the camera."""
    poses = np.asarray(snap.robot_poses, dtype=float).reshape(-1, 3)
    pts = np.column_stack((poses[:, 0], poses[:, 1], top_z_m[: len(poses)]))
    uv, _ = project_points(loop.world.intrinsics(DVS), snap.camera_poses[DVS], pts)
    return uv


def cell(value, decimals: int = 1) -> str:
    """A table cell from a number of the results: fixed decimals, thousands separated; ``–`` for None/NaN."""
    if value is None or isinstance(value, str):
        return DASH if value is None else value
    if isinstance(value, bool):
        return "yes" if value else "no"
    v = float(value)
    if not math.isfinite(v):
        return DASH
    return f"{v:,.{decimals}f}"


def cells(values, decimals: int = 2) -> str:
    """Several numbers in one cell, comma-and-space separated (``–`` when there are none)."""
    values = [v for v in values if v is not None]
    return ", ".join(f"{float(v):.{decimals}f}" for v in values) if values else DASH


def md_table(header: list[str], rows: list[list[str]]) -> str:
    """A GitHub-flavoured markdown table."""
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def jsonable(obj):
    """Plain JSON values from nested dicts/lists/tuples with numpy scalars and arrays; NaN → None."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, (np.bool_, bool)):
        return bool(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else None
    return obj


def mean_std(values) -> tuple[float | None, float | None]:
    """Mean and (population) standard deviation, None for an empty input."""
    a = np.asarray(values, dtype=float)
    a = a[np.isfinite(a)]
    if a.size == 0:
        return None, None
    return float(a.mean()), float(a.std())


NEW_SUMMARY_KEYS = (
    "oscillating",
    "oscillation_px",
    "oscillation_growth",
    "first_toward_command_s",
    "toward_2mm_s",
    "backward_excursion_mm",
)
"""Summary keys of issue 18 (stability by oscillation, latency toward the target), kept beside
``SUMMARY_KEYS`` when the stored run has them (a run stored before them has not: the picking then
asks for them, :func:`evservo.runs.gains.stable`)."""
