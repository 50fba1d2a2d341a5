"""What the panels draw, taken out of a core snapshot in one place.

The GUI never reaches into the core's objects anywhere else: :func:`view_of` reads an
:class:`evservo.loop.Snapshot` and the recent packets of a :class:`DisplayWindow`
and returns a plain :class:`View` of numpy arrays (pixels, µs, metres). A band the user fixed
while paused (in the settings, not yet run by the loop) is shown at once: τ1, τ2 and the classes of
the window's transitions as the next step will give them (:func:`band_pending`). A part the
snapshot does not have at that moment (no AVF, no frame yet) is ``None`` and the panel
that needs it says so instead of failing.

A snapshot carries the pipeline result of its *last packet* only (a few ms); the GUI
shows every ~40 ms, so the sim thread keeps the packets of the last window in a
:class:`DisplayWindow` (references to the results' own arrays, no copies) and the GUI
thread concatenates them.
"""

from __future__ import annotations

import collections
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, TypeAlias

import numpy as np
from numpy.typing import ArrayLike

from evservo.control.desired import TRACKER_SD
from evservo.pipeline.classify import classify
from evservo.pipeline.config import ClassifyConfig
from evservo.world.assets import DVS_FRAME as DVS
from evservo.world.assets import RGB_FRAME as RGB
from evservo.world.cameras import DVS128_SPEC, RGB_SPEC

if TYPE_CHECKING:
    from evservo.loop import LoopSettings, Snapshot
    from evservo.pipeline import PipelineResult

    from .replay_source import ReplaySnapshot

AnySnapshot: TypeAlias = "Snapshot | ReplaySnapshot"
"""What a loop publishes and :func:`view_of` reads: a simulation step's :class:`evservo.loop.Snapshot`, or a
replay's :class:`~evservo_app.logic.replay_source.ReplaySnapshot`."""

CAMERA_LABELS = {DVS: "event camera (DVS128)", RGB: "conventional camera"}
DEFAULT_FOV_ASPECT = {
    name: (math.radians(spec.fov_deg), spec.width / spec.height) for name, spec in ((DVS, DVS128_SPEC), (RGB, RGB_SPEC))
}
"""Vertical field of view (rad) and aspect ratio of each camera's frustum in the 3D view."""


class DisplayWindow:
    """The pipeline results of the last ``window_us`` µs, appended by the sim thread.

    :meth:`add` returns an immutable tuple of the results in the window, safe to hand to
    another thread (the results are frozen and own their arrays).
    """

    def __init__(self) -> None:
        self._results: collections.deque[PipelineResult] = collections.deque()

    def clear(self) -> None:
        self._results.clear()

    def add(self, result: PipelineResult | None, window_us: int) -> tuple[PipelineResult, ...]:
        """Add ``result`` (None, or the very result added last — a live step that waited for a packet republishes
        it — adds nothing) and return the window."""
        if result is not None and not (self._results and result is self._results[-1]):
            if self._results and result.t_us < self._results[-1].t_us:
                self._results.clear()  # time went back: a reset or a new scenario
            self._results.append(result)
            while self._results and self._results[0].t_us <= result.t_us - window_us:
                self._results.popleft()
        return tuple(self._results)


@dataclass(frozen=True)
class View:
    """GUI-ready state. Pixels: column x, row y, origin at the top-left pixel's centre."""

    sim_time_s: float
    stage: int | None
    stage_reason: str
    stage_forced: bool
    mode: str
    sensor_shape: tuple[int, int]  # (height, width) of the event camera
    events: np.ndarray | None  # EVENT_DTYPE, raw events of the display window
    n_filtered: int
    transitions: np.ndarray | None  # TRANSITION_DTYPE of the window
    classes: np.ndarray | None  # (N,) 0 fast, 1 band, 2 slow
    cluster_centres_px: np.ndarray | None  # (M, 2)
    cluster_radii_px: np.ndarray | None  # (M,)
    cluster_classes: np.ndarray | None  # (M,)
    tracked_cluster: int | None  # index into the cluster arrays
    avf_px: np.ndarray | None  # (4, 2): P1, P2, V1, V2
    s_d_px: np.ndarray | None  # (4, 2) s_d of the event camera
    rgb: np.ndarray | None  # (H, W, 3) uint8 conventional camera frame
    rgb_time_s: float | None  # when that frame was taken (sim s)
    classical_px: np.ndarray | None  # (4, 2) in conventional-camera pixels
    sd_rgb_px: np.ndarray | None  # (4, 2) s_d of the conventional camera
    hist_counts: np.ndarray | None  # (B,)
    hist_edges_us: np.ndarray | None  # (B + 1,)
    tau1_us: float | None
    tau2_us: float | None
    tau_b_us: float | None
    error_px: float | None
    lost: bool
    event_rate_hz: float | None
    q: np.ndarray | None  # (7,) joint positions, rad
    robot_poses: list[np.ndarray]  # 4×4 T_world_robot, one per mobile robot
    camera_poses: dict[str, np.ndarray]  # camera frame name → 4×4 T_world_camera
    lambda_per_s: float | None
    loop_rtf: float | None  # the loop's own sim/wall since its reset
    tracker_clusters: np.ndarray | None = None  # TRACKER_CLUSTER_DTYPE of the last packet (None: not run)
    tracker_tracked_id: int = -1  # id of the tracked tracker cluster (−1 none)
    tracker_px: np.ndarray | None = None  # (4, 2) the tracker's P1, P2, V1, V2
    source: str = "avf"  # stage 2's source: "avf" or "tracker"
    lambda_classical_per_s: float | None = None  # the frame camera's gain (1/s)


def pose_matrix(x_m: float, y_m: float, yaw_rad: float, z_m: float = 0.0) -> np.ndarray:
    """4×4 T_world_robot of a planar pose (x, y, yaw about +z) at height z."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    T = np.eye(4)
    T[:2, :2] = [[c, -s], [s, c]]
    T[:3, 3] = (x_m, y_m, z_m)
    return T


def _points(a: ArrayLike | None) -> np.ndarray | None:
    if a is None:
        return None
    a = np.asarray(a, dtype=float)
    return a.reshape(4, 2) if a.size == 8 and np.all(np.isfinite(a)) else None


def _concat(arrays: list[np.ndarray]) -> np.ndarray | None:
    arrays = [a for a in arrays if a is not None]
    if not arrays:
        return None
    return np.concatenate(arrays) if len(arrays) > 1 else arrays[0]


def band_pending(settings: LoopSettings | None, band_us: tuple[float, float] | None) -> tuple[int, int] | None:
    """The band (µs) the user fixed in ``settings`` when the loop has not run it yet (its snapshot's band is
    ``band_us``): a change made while paused, which the loop takes at its next step. None otherwise."""
    stages = getattr(settings, "stages", None)
    classify_cfg = getattr(getattr(settings, "pipeline", None), "classify", None)
    if not getattr(stages, "band_fixed_by_user", False) or classify_cfg is None:
        return None
    fixed = (int(classify_cfg.tau1_us), int(classify_cfg.tau2_us))
    if band_us is not None and (int(band_us[0]), int(band_us[1])) == fixed:
        return None
    return fixed


def view_of(snap: AnySnapshot, window: tuple[PipelineResult, ...] = (), settings: LoopSettings | None = None) -> View:
    """Extract a :class:`View` from a core snapshot and the display window's results."""
    result = getattr(snap, "pipeline_result", None)
    results = list(window) or ([result] if result is not None else [])
    cfg = getattr(snap, "pipeline_config", None) or getattr(settings, "pipeline", None)
    size = cfg.sensor_size if cfg is not None else None
    shape = (int(size.height), int(size.width)) if size is not None else (128, 128)
    clusters = getattr(result, "clusters", None)
    centres = radii = cls = tracked = None
    if clusters is not None and len(clusters):
        centres = np.column_stack((clusters["x"], clusters["y"])).astype(float)
        cls = np.asarray(clusters["cls"], dtype=int)
        radii = np.full(len(clusters), float(cfg.cluster.r_px) if cfg is not None else 25.0)
        hits = np.flatnonzero(clusters["id"] == getattr(result, "tracked_cluster_id", -1))
        tracked = int(hits[0]) if hits.size else None
    avf = getattr(result, "avf", None)
    tracked_result = getattr(result, "tracker", None)
    classical = getattr(snap, "classical", None)
    sd = getattr(snap, "s_d_px_by_source", None) or {}
    band = getattr(snap, "band_us", None)
    transitions = _concat([r.transitions for r in results])
    classes = _concat([np.asarray(r.classes) for r in results])
    pending = band_pending(settings, band)
    if pending is not None:  # set while paused: the window's transitions as the next step will class them
        band = pending
        if transitions is not None:
            classes = classify(transitions["dt"], ClassifyConfig(*pending))
    robots = getattr(snap, "robot_poses", None)
    robot_poses = (
        [pose_matrix(*row[:3]) for row in np.asarray(robots, dtype=float).reshape(-1, 3)] if robots is not None else []
    )
    return View(
        sim_time_s=float(getattr(snap, "sim_time_s", 0.0)),
        stage=getattr(snap, "stage", None),
        stage_reason=str(getattr(snap, "stage_reason", "") or ""),
        stage_forced=bool(getattr(snap, "stage_forced", False)),
        mode=str(getattr(snap, "mode", "") or ""),
        sensor_shape=shape,
        events=_concat([r.events for r in results]),
        n_filtered=int(sum(len(r.filtered) for r in results)),
        transitions=transitions,
        classes=classes,
        cluster_centres_px=centres,
        cluster_radii_px=radii,
        cluster_classes=cls,
        tracked_cluster=tracked,
        avf_px=_points(getattr(avf, "points_px", None)),
        s_d_px=_points(sd.get(TRACKER_SD if getattr(settings, "source", "avf") == "tracker" else DVS, sd.get(DVS))),
        rgb=getattr(snap, "rgb", None),
        rgb_time_s=getattr(snap, "rgb_time_s", None),
        classical_px=_points(getattr(classical, "points_px", None)),
        sd_rgb_px=_points(sd.get(RGB)),
        hist_counts=getattr(result, "histogram_counts", None),
        hist_edges_us=getattr(result, "histogram_edges_us", None),
        tau1_us=float(band[0]) if band is not None else None,
        tau2_us=float(band[1]) if band is not None else None,
        tau_b_us=getattr(snap, "tau_b_us", None),
        error_px=getattr(snap, "error_px", None),
        lost=bool(getattr(snap, "lost", False)),
        event_rate_hz=getattr(snap, "event_rate_eps", None),
        q=np.asarray(snap.q, dtype=float) if getattr(snap, "q", None) is not None else None,
        robot_poses=robot_poses,
        camera_poses={k: np.asarray(v, dtype=float) for k, v in (getattr(snap, "camera_poses", None) or {}).items()},
        lambda_per_s=getattr(snap, "lambda_per_s", None),
        loop_rtf=getattr(snap, "rtf_steps_only", None),
        tracker_clusters=None if tracked_result is None else tracked_result.clusters,
        tracker_tracked_id=-1 if tracked_result is None else int(tracked_result.tracked_id),
        tracker_px=None if tracked_result is None else _points(tracked_result.points_px),
        source=str(getattr(settings, "source", "avf") or "avf"),
        lambda_classical_per_s=getattr(snap, "lambda_classical_per_s", None),
    )
