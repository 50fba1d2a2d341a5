"""Desired features s_d, one set per feature source, and the shipped default.

Captured as in the paper (section 3.2): the arm stays still, the mobile robot passes under
the camera, and the features seen when the robot's centre is at the event camera's image
centre are stored. Per source (camera name → :class:`DesiredFeatures`):

- ``"dvs_optical"``: the AVF's four points (P1, P2, V1, V2), DVS pixels;
- ``"rgb_optical"``: the classical four points at the same robot position, frame-camera pixels;
- ``"dvs_optical:tracker"``: the event tracker's four points, DVS pixels.

``target_centre_px`` is where the robot's true centre (from the simulator) projected in that
camera at the capture: the reference of the image error a run reports. Every source describes
the same arm pose over the robot, so a switch of source does not move the goal.

The default lives in ``assets/sd_default.json``, written by ``assets/capture_sd.py``; the
textured robot top has its own (``assets/sd_textured.json``, ``capture_sd.py --robot-top textured``):
its AVF points lie elsewhere on the robot. :func:`default_sd_path` picks the file by top.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..world.assets import CAMERA_FRAMES, DVS_FRAME

TRACKER_SD = DVS_FRAME + ":tracker"
"""The s_d of the event tracker's four points (DVS pixels): its centre is the events' centroid, not
the AVF's, so it has its own entry."""
SOURCES = CAMERA_FRAMES + (TRACKER_SD,)
"""The feature sources that have an s_d: the AVF (DVS), the frame camera and the event tracker."""

DEFAULT_SD_PATH = Path(__file__).resolve().parents[2] / "assets" / "sd_default.json"
SD_PATHS = {"two_tone": DEFAULT_SD_PATH, "textured": DEFAULT_SD_PATH.with_name("sd_textured.json")}
"""The shipped s_d per robot top (evservo.world.assets.ROBOT_TOPS)."""


def default_sd_path(robot_top: str = "two_tone") -> Path:
    """The shipped s_d file for robot top ``robot_top`` (a key of :data:`SD_PATHS`)."""
    if robot_top not in SD_PATHS:
        raise ValueError(f"robot_top must be one of {tuple(SD_PATHS)}, got {robot_top!r}")
    return SD_PATHS[robot_top]


@dataclass(frozen=True)
class DesiredFeatures:
    """s_d of one source: ``points_px`` (4, 2) P1, P2, V1, V2 and ``target_centre_px`` (2,), pixels."""

    points_px: np.ndarray
    target_centre_px: np.ndarray

    def __post_init__(self) -> None:
        pts = np.asarray(self.points_px, dtype=np.float64)
        ctr = np.asarray(self.target_centre_px, dtype=np.float64)
        if pts.shape != (4, 2) or not np.all(np.isfinite(pts)):
            raise ValueError(f"DesiredFeatures.points_px must be 4 finite (x, y) pixel points, got {pts.shape}")
        if ctr.shape != (2,) or not np.all(np.isfinite(ctr)):
            raise ValueError(f"DesiredFeatures.target_centre_px must be a finite (x, y), got {ctr.shape}")
        pts.setflags(write=False)
        ctr.setflags(write=False)
        object.__setattr__(self, "points_px", pts)
        object.__setattr__(self, "target_centre_px", ctr)


def sd_to_json(sd: dict[str, DesiredFeatures], meta: dict | None = None) -> str:
    """The JSON text of a set of s_d (one entry per source) with free-form ``meta``."""
    out = {"meta": meta or {}}
    for name, d in sd.items():
        out[name] = {"points_px": d.points_px.tolist(), "target_centre_px": d.target_centre_px.tolist()}
    return json.dumps(out, indent=2) + "\n"


def load_sd(path: Path | str = DEFAULT_SD_PATH) -> dict[str, DesiredFeatures]:
    """Read s_d from a JSON file written by :func:`sd_to_json`; errors name the file and the key."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"s_d file {path} does not exist; regenerate it with `python assets/capture_sd.py`")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}: not valid JSON: {exc}") from None
    sd = {}
    for name in SOURCES:
        if name in data:
            try:
                sd[name] = DesiredFeatures(data[name]["points_px"], data[name]["target_centre_px"])
            except (KeyError, TypeError, ValueError) as exc:
                raise ValueError(f"{path}: entry {name!r} is malformed ({exc})") from None
    unknown = set(data) - set(SOURCES) - {"meta"}
    if unknown:
        raise ValueError(f"{path}: unknown entries {sorted(unknown)}; the sources are {SOURCES}")
    if not sd:
        raise ValueError(f"{path}: holds no s_d; expected entries {SOURCES}")
    return sd
