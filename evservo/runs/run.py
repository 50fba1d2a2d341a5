"""A headless run of a scenario: the closed loop stepped to the end, its trace and its summary.

:func:`run_scenario` steps a :class:`~evservo.loop.ClosedLoop` for the scenario's duration and
returns a :class:`RunResult`: the :class:`Trace` (one row per control step) and the summary
(a plain dict, JSON-ready). :func:`write_outputs` writes ``trace.npz``, ``summary.json`` and
the PNG plots (:mod:`evservo.runs.plots`).

Summary keys (units in the names): ``lost`` — the tracked robot's true centre left the active
camera's image at some step (ground truth, not the features); ``rms_error_px``,
``max_error_px`` — image error of the true centre from its desired place, DVS pixels;
``response_latency_s`` — motion onset → the camera has moved ``MOTION_THRESHOLD_M`` from where
it was at the onset (None if it never did); ``command_latency_s`` — motion onset → the first command
asking the camera for ``COMMAND_SPEED_M_S`` (:func:`command_latency_s`); ``stage_switch_times_s``
(with ``stage_switches``: time, from, to, reason); ``sim_time_s``, ``wall_time_s``, ``rtf``, ``timing_s`` (per part),
``seed``, ``mode``, ``scenario``, ``speed_m_s``, ``lambda_per_s``, ``lambda_classical_per_s``,
``dvs_rate_hz`` (the packet rate) and ``dvs_samples`` (renders fed to the DVS model), ``frame_rate_hz``,
``frame_exposure_ms``, ``frame_delay_ms``, ``frames`` and ``frame_renders`` (the frame camera's pipeline
and what it took), ``arm_command_period_ms``, ``renderer``, ``feedforward``, ``peak_camera_speed_m_s``
(:func:`peak_speed_m_s`), ``lost_at_s`` (first lost step), ``camera_reversals`` (:func:`velocity_reversals`),
``max_axis_tilt_deg`` and ``camera_height_range_m`` (the hold terms at work) and ``steps``. The estimator
(``LoopSettings.estimator``): ``estimator`` (its kind), and over the servoing steps (stages 2–3) from the
motion onset, ``no_features_fraction`` (steps whose source measured no features) and ``bridged_fraction``
(steps served by the estimator's prediction instead; :func:`feature_fractions`).

Stability and response (:func:`response_figures`): ``oscillating`` — the true image error oscillates
outside the target's start and stop windows (:mod:`evservo.runs.stability`; None when the run is too
short to judge), decided on
``oscillation_px`` (sustained periodic amplitude, px), ``oscillation_growth`` (envelope ratio, last to
first segment) with ``oscillation_hz`` and ``oscillation_judged_s``; ``camera_reversals`` stays as a
figure. Toward the target (:mod:`evservo.runs.latency`), each from the onset: ``first_toward_command_s``
(first command with 1 cm/s along the target's true direction of motion), ``toward_2mm_s`` (first 2 mm
of camera motion along it) and ``backward_excursion_mm`` (largest camera motion against it).
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..events import concatenate
from ..io.atomic import output_set
from ..loop import DVS, TIMING_PARTS, ClosedLoop, LoopSettings
from .latency import backward_excursion_m, first_toward_command_s, toward_motion_s
from .stability import DEFAULT_STABILITY, StabilityConfig, oscillation

MOTION_THRESHOLD_M = 0.002
"""The arm counts as moving once its event camera has moved this far (m, horizontal)."""
COMMAND_SPEED_M_S = 0.01
"""A command counts as the servo's response once it asks the camera for this speed (m/s; an
assumption: well above the servo's command at rest, far below any tracking speed)."""


@dataclass(frozen=True)
class Trace:
    """Per-step arrays (length = steps): ``time_s``, ``stage``, ``s_px`` (n, 4, 2, NaN without
    features), ``s_d_px`` (n, 4, 2), ``active_camera`` (0 DVS, 1 frame camera), ``error_px``, ``lost``,
    ``q`` (n, 7), ``camera_xyz_m`` (n, 3) of the DVS, ``camera_yaw_rad``, ``camera_axis_tilt_deg``
    (angle of the optical axis from straight down), ``object_pose`` (n, R, 3) x, y, yaw per robot,
    ``target_px`` (n, 2) true centre in the DVS image, ``feature_state`` (:data:`FEATURE_STATES`: the
    index of the features' state, none, measured or bridged), ``command_world_m_s`` (n, 3) the commanded camera
    velocity in the world frame (m/s), ``class_counts`` (n, 3) transitions per
    class, ``n_events``, ``tau1_us``, ``tau2_us``, ``dt_us``/``dt_stage`` (every transition's Δt
    and the stage at its packet)."""

    arrays: dict[str, np.ndarray]

    def __getitem__(self, key: str) -> np.ndarray:
        return self.arrays[key]


@dataclass(frozen=True)
class RunResult:
    trace: Trace
    summary: dict
    events: np.ndarray | None = None
    """The simulated DVS stream (every packet, before the noise filter) when recorded, else None."""


FEATURE_STATES = ("none", "measured", "bridged")
"""The trace's ``feature_state`` codes: the index of :attr:`Snapshot.feature_state <evservo.loop.Snapshot>`."""
_NO_POINTS = np.full((4, 2), np.nan)
_NO_COUNTS = np.zeros(3, int)


class TraceRecorder:
    """Collects one row per snapshot (the camera's yaw and tilt from its pose's entries, in
    :meth:`trace`, one array operation each instead of one per step)."""

    def __init__(self) -> None:
        self.rows: dict[str, list] = {
            k: []
            for k in (
                "time_s",
                "stage",
                "s_px",
                "s_d_px",
                "active_camera",
                "error_px",
                "lost",
                "q",
                "camera_xyz_m",
                "camera_yaw_rad",  # filled in by trace()
                "camera_axis_tilt_deg",  # filled in by trace()
                "object_pose",
                "target_px",
                "feature_state",
                "class_counts",
                "n_events",
                "command_speed_m_s",
                "command_world_m_s",
                "tau1_us",
                "tau2_us",
            )
        }
        self._axes: list[tuple[float, float, float]] = []  # T[1, 0], T[0, 0], T[2, 2] of the DVS per row
        self.dt_us: list[np.ndarray] = []
        self.dt_stage: list[np.ndarray] = []
        self.switches: list[tuple[float, int, int, str]] = []
        self._stage: int | None = None

    def add(self, snap) -> None:
        r = self.rows
        nan4 = _NO_POINTS
        T = snap.camera_poses[DVS]
        r["time_s"].append(snap.sim_time_s)
        r["stage"].append(snap.stage)
        r["s_px"].append(nan4 if snap.s_px is None else snap.s_px)
        r["s_d_px"].append(nan4 if snap.s_d_px is None else snap.s_d_px)
        r["active_camera"].append(0 if snap.active_camera == DVS else 1)
        r["error_px"].append(snap.error_px)
        r["lost"].append(snap.lost)
        r["q"].append(snap.q)
        r["camera_xyz_m"].append(T[:3, 3])
        self._axes.append((T[1, 0], T[0, 0], T[2, 2]))
        r["object_pose"].append(snap.robot_poses)
        r["target_px"].append(snap.target_px[DVS])
        r["feature_state"].append(FEATURE_STATES.index(snap.feature_state))
        res = snap.pipeline_result
        r["class_counts"].append(_NO_COUNTS if res is None else res.class_counts)
        r["n_events"].append(snap.n_events)
        r["command_speed_m_s"].append(float(np.linalg.norm(snap.twist_cmd[:3])))
        R = snap.camera_poses[snap.active_camera][:3, :3]  # the twist is in the active camera's frame
        r["command_world_m_s"].append(R @ np.asarray(snap.twist_cmd[:3], dtype=float))
        r["tau1_us"].append(snap.band_us[0])
        r["tau2_us"].append(snap.band_us[1])
        if res is not None and len(res.transitions):
            self.dt_us.append(np.asarray(res.transitions["dt"], dtype=np.int64))
            self.dt_stage.append(np.full(len(res.transitions), snap.stage, np.int8))
        if self._stage is not None and snap.stage != self._stage:
            self.switches.append((snap.sim_time_s, self._stage, snap.stage, snap.stage_reason))
        self._stage = snap.stage

    def trace(self) -> Trace:
        arrays = {k: np.asarray(v) for k, v in self.rows.items()}
        r10, r00, r22 = np.asarray(self._axes, dtype=float).reshape(-1, 3).T
        arrays["camera_yaw_rad"] = np.arctan2(r10, r00)
        arrays["camera_axis_tilt_deg"] = np.degrees(np.arccos(np.clip(-r22, -1.0, 1.0)))
        arrays["dt_us"] = np.concatenate(self.dt_us) if self.dt_us else np.zeros(0, np.int64)
        arrays["dt_stage"] = np.concatenate(self.dt_stage) if self.dt_stage else np.zeros(0, np.int8)
        return Trace(arrays)


def feature_fractions(stage, feature_state, time_s, onset_s: float | None) -> tuple[float | None, float | None]:
    """Of the servoing steps (stage 2 or 3) at or after ``onset_s`` (all of them without an onset):
    the fraction whose source measured no features, and the fraction the estimator bridged; None
    without such steps."""
    stage, state, t = np.asarray(stage), np.asarray(feature_state), np.asarray(time_s)
    mask = stage >= 2
    if onset_s is not None:
        mask &= t >= onset_s - 1e-9
    n = int(np.count_nonzero(mask))
    if n == 0:
        return None, None
    bridged = FEATURE_STATES.index("bridged")
    return float(np.count_nonzero(state[mask] != 1)) / n, float(np.count_nonzero(state[mask] == bridged)) / n


def response_latency_s(time_s, camera_xy, onset_s: float | None, threshold_m: float = MOTION_THRESHOLD_M):
    """Seconds from ``onset_s`` to the first step whose camera position is ``threshold_m`` from its
    position at the onset; None when there is no onset or the camera never moves that far."""
    if onset_s is None:
        return None
    time_s, camera_xy = np.asarray(time_s), np.asarray(camera_xy)
    after = np.nonzero(time_s >= onset_s - 1e-9)[0]
    if after.size == 0:
        return None
    i0 = after[0]
    moved = np.linalg.norm(camera_xy[i0:] - camera_xy[i0], axis=1) >= threshold_m
    if not moved.any():
        return None
    return float(time_s[i0 + int(np.argmax(moved))] - onset_s)


def command_latency_s(time_s, command_speed_m_s, onset_s: float | None, threshold_m_s: float = COMMAND_SPEED_M_S):
    """Seconds from ``onset_s`` to the first step (at or after it) whose commanded camera speed reaches
    ``threshold_m_s``: the servo's first response, before the arm's dynamics; None if it never does."""
    if onset_s is None:
        return None
    time_s, speed = np.asarray(time_s), np.asarray(command_speed_m_s)
    hit = np.nonzero((time_s >= onset_s - 1e-9) & (speed >= threshold_m_s))[0]
    return float(time_s[hit[0]] - onset_s) if hit.size else None


def velocity_reversals(time_s, camera_xy, min_speed_m_s: float = 0.02) -> int:
    """How often the camera's horizontal velocity turns round (component along its mean direction of
    travel, counted where |v| > ``min_speed_m_s``): 0–1 for a damped servo (an overshoot at the
    stop), many for an oscillating one."""
    time_s, xy = np.asarray(time_s), np.asarray(camera_xy)
    if time_s.size < 3:
        return 0
    d = xy[-1] - xy[0]
    if np.linalg.norm(d) < 1e-9:
        return 0
    along = xy @ (d / np.linalg.norm(d))
    v = np.gradient(along, time_s)
    sign = np.sign(v[np.abs(v) > min_speed_m_s])
    return int(np.count_nonzero(sign[1:] != sign[:-1]))


def peak_speed_m_s(time_s, camera_xy) -> float:
    """The camera's highest horizontal speed (m/s) between two consecutive trace rows."""
    time_s, xy = np.asarray(time_s, dtype=float), np.asarray(camera_xy, dtype=float)
    if time_s.size < 2:
        return 0.0
    return float(np.max(np.linalg.norm(np.diff(xy, axis=0), axis=1) / np.diff(time_s)))


def motion_onset_s(scenario, settings: LoopSettings) -> float | None:
    """The tracked robot's motion onset in simulated time (s; its path's, stretched by the live speed
    scale), or None when it never moves."""
    onset = scenario.target.motion_onset_s
    return None if onset is None else onset / settings.robot_speed_scale


def response_figures(trace: Trace, target_robot: int, onset: float | None, stability: StabilityConfig) -> dict:
    """The summary's oscillation verdict (:mod:`evservo.runs.stability`) and toward-the-target latencies
    (:mod:`evservo.runs.latency`) of a trace; the target's world x, y is its ``object_pose`` row."""
    tr = trace.arrays
    t = tr["time_s"]
    if t.size < 3:
        return {
            "oscillating": None,
            "oscillation_px": None,
            "oscillation_growth": None,
            "oscillation_hz": None,
            "oscillation_judged_s": 0.0,
            "first_toward_command_s": None,
            "toward_2mm_s": None,
            "backward_excursion_mm": None,
        }
    target_xy = tr["object_pose"][:, target_robot, :2]
    cam_xy = tr["camera_xyz_m"][:, :2]
    osc = oscillation(t, tr["target_px"], target_xy, onset, stability)
    back = backward_excursion_m(t, cam_xy, target_xy, onset)
    return {
        "oscillating": osc.oscillating,
        "oscillation_px": osc.amplitude_px,
        "oscillation_growth": osc.growth,
        "oscillation_hz": osc.frequency_hz,
        "oscillation_judged_s": osc.judged_s,
        "first_toward_command_s": first_toward_command_s(t, tr["command_world_m_s"][:, :2], target_xy, onset),
        "toward_2mm_s": toward_motion_s(t, cam_xy, target_xy, onset),
        "backward_excursion_mm": None if back is None else 1e3 * back,
    }


def summarise(
    trace: Trace,
    switches: list,
    loop: ClosedLoop,
    wall_time_s: float,
    speed_m_s: float | None,
    stability: StabilityConfig = DEFAULT_STABILITY,
) -> dict:
    """The summary dict of a finished run (module docstring); ``switches`` as TraceRecorder keeps them."""
    tr = trace.arrays
    sc, s = loop.scenario, loop.settings
    onset = motion_onset_s(sc, s)
    err = tr["error_px"]
    lost = tr["lost"].astype(bool)
    snap = loop.snapshot
    wall_steps = sum(snap.timing_total_s.values())
    no_features, bridged = feature_fractions(tr["stage"], tr["feature_state"], tr["time_s"], onset)
    return {
        "scenario": sc.name,
        "mode": s.mode,
        "seed": sc.seed,
        "speed_m_s": speed_m_s if speed_m_s is not None else sc.target.max_speed_m_s * s.robot_speed_scale,
        "lambda_per_s": s.lambda_per_s,
        "lambda_classical_per_s": s.lambda_classical_per_s,
        "dvs_rate_hz": sc.dvs_rate_hz,
        "dvs_samples": int(loop.dvs_samples),
        "frame_rate_hz": sc.frame_camera.frame_rate_hz,
        "frame_exposure_ms": 1e3 * sc.frame_camera.exposure_s,
        "frame_delay_ms": 1e3 * sc.frame_camera.delay_s,
        "frames": int(loop.frame_source.frames),
        "frame_renders": int(loop.frame_source.renders),
        "arm_command_period_ms": 1e3 * sc.arm_drive.command_period_s,
        "renderer": sc.renderer,
        "feedforward": bool(s.feedforward),
        "estimator": s.estimator,
        "no_features_fraction": no_features,
        "bridged_fraction": bridged,
        "peak_camera_speed_m_s": peak_speed_m_s(tr["time_s"], tr["camera_xyz_m"][:, :2]) if err.size else 0.0,
        "lost": bool(lost.any()),
        "lost_at_s": float(tr["time_s"][np.argmax(lost)]) if lost.any() else None,
        "rms_error_px": float(np.sqrt(np.nanmean(err**2))) if err.size else None,
        "max_error_px": float(np.nanmax(err)) if err.size else None,
        "response_latency_s": response_latency_s(tr["time_s"], tr["camera_xyz_m"][:, :2], onset),
        "command_latency_s": command_latency_s(tr["time_s"], tr["command_speed_m_s"], onset),
        "motion_onset_s": onset,
        "stage_switch_times_s": [sw[0] for sw in switches],
        "stage_switches": [{"time_s": t, "from": a, "to": b, "reason": why} for t, a, b, why in switches],
        "camera_reversals": velocity_reversals(tr["time_s"], tr["camera_xyz_m"][:, :2]) if err.size else 0,
        **response_figures(trace, sc.target_robot, onset, stability),
        "max_axis_tilt_deg": float(np.max(tr["camera_axis_tilt_deg"])) if err.size else None,
        "camera_height_range_m": [float(np.min(tr["camera_xyz_m"][:, 2])), float(np.max(tr["camera_xyz_m"][:, 2]))]
        if err.size
        else None,
        "sim_time_s": float(snap.sim_time_s),
        "wall_time_s": float(wall_time_s),
        "rtf": float(snap.sim_time_s / wall_time_s) if wall_time_s > 0 else None,
        "rtf_steps_only": float(snap.rtf_steps_only),
        "timing_s": {k: float(snap.timing_total_s[k]) for k in TIMING_PARTS},
        "wall_in_steps_s": float(wall_steps),
        "steps": int(snap.step_index),
    }


def run_scenario(
    scenario,
    settings: LoopSettings | None = None,
    duration_s: float | None = None,
    progress: Callable[[float, float], None] | None = None,
    speed_m_s: float | None = None,
    record: bool = False,
    stability: StabilityConfig | None = None,
    dvs_when_idle: bool | None = None,
) -> RunResult:
    """Run ``scenario`` headless for ``duration_s`` (default: the scenario's) and summarise it.

    ``progress(sim_time_s, duration_s)`` is called after every step (a progress bar).
    ``record`` keeps the DVS sensor's whole event stream in :attr:`RunResult.events`.
    ``stability``: the oscillation rule's thresholds. Given, a run too short to hold its windows after
    the target's onset is refused before it starts (:meth:`StabilityConfig.check_run`); None (the
    defaults, :data:`DEFAULT_STABILITY`) lets a short run through with ``oscillating`` None (not judged).
    ``dvs_when_idle``: simulate the DVS while no stage needs it (mode classical;
    :attr:`ClosedLoop.dvs_when_idle <evservo.loop.ClosedLoop>`); None: only when ``record`` keeps its
    stream. Without it a classical run's control is bit for bit the same and its trace has no events
    (``n_events`` 0, no transitions, no pipeline result), for 1.8× the real-time factor (sudden start,
    3 s, alternating runs on this 2-core machine: ``scripts/measure_idle_dvs.py``, docs/results.md).
    """
    duration = scenario.duration_s if duration_s is None else duration_s
    if stability is None:
        stability = DEFAULT_STABILITY
    else:
        if not isinstance(stability, StabilityConfig):
            raise TypeError(f"stability must be a StabilityConfig or None, got {stability!r}")
        onset = motion_onset_s(scenario, scenario.settings)
        if onset is not None:
            stability.check_run(duration, onset)
    wall0 = time.perf_counter()
    loop = ClosedLoop(scenario, settings, dvs_when_idle=record if dvs_when_idle is None else dvs_when_idle)
    rec = TraceRecorder()
    packets: list[np.ndarray] = []
    n_steps = int(round(duration / loop.dt_s))
    try:
        for _ in range(n_steps):
            snap = loop.step()
            rec.add(snap)
            if record and snap.pipeline_result is not None:
                packets.append(snap.pipeline_result.events)
            if progress is not None:
                progress(snap.sim_time_s, duration)
        trace = rec.trace()
        summary = summarise(trace, rec.switches, loop, time.perf_counter() - wall0, speed_m_s, stability)
    finally:
        loop.close()
    return RunResult(trace, summary, concatenate(packets) if record else None)


RUN_OUTPUTS = frozenset({"trace.npz", "summary.json", "error.png", "features.png", "dt_histograms.png"})
"""The files :func:`write_outputs` writes: an ``--out`` holding only these is an earlier run, replaced whole."""
TRACE_BYTES_PER_STEP = 400
"""Room for one control step in ``trace.npz`` (bytes; a 3 s sudden-start run of 3,000 steps wrote 305 kB)."""
PLOT_BYTES = 2_000_000
"""Room for the PNG plots of one run (bytes; the sudden-start run's three took 110 kB)."""


RECORD_BYTES_PER_S = 2_000_000
"""Room for one simulated second of a ``--record`` event file (bytes; the 3 s sudden-start wrote 383 kB as .npz)."""


def expected_output_bytes(duration_s: float, dt_s: float, plots: bool = True, record: bool = False) -> int:
    """Free space a run's outputs need (bytes), with a wide margin: what the pre-run check asks for."""
    steps = max(1.0, duration_s / dt_s)
    extra = (PLOT_BYTES if plots else 0) + (RECORD_BYTES_PER_S * duration_s if record else 0)
    return int(TRACE_BYTES_PER_STEP * steps + extra) + 100_000


def write_outputs(result: RunResult, out_dir: Path | str, plots: bool = True, extra=None) -> list[Path]:
    """Write ``trace.npz``, ``summary.json`` and (``plots``) the PNG plots into ``out_dir`` as one set
    (:func:`evservo.io.atomic.output_set`: all of them replace the earlier set at once, or none does).
    ``extra(stage)`` may write more files into the set (a recording named inside ``out_dir``)."""
    out = Path(out_dir)
    with output_set(out) as stage:
        with open(stage / "trace.npz", "wb") as f:
            np.savez_compressed(f, **result.trace.arrays)
        (stage / "summary.json").write_text(json.dumps(result.summary, indent=2) + "\n")
        names = ["trace.npz", "summary.json"]
        if plots:
            from .plots import plot_run

            names += [p.name for p in plot_run(result, stage)]
        if extra is not None:
            names += [p.name for p in extra(stage)]
    return [out / name for name in names]
