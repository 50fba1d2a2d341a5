"""The closed loop's state after a step, frozen, for readers on other threads (the app's GUI)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..control.classical import ClassicalFeatures
from ..pipeline.chain import PipelineResult
from ..pipeline.config import PipelineConfig

TIMING_PARTS = ("physics", "render_dvs", "render_rgb", "sensor", "pipeline", "control")
"""The parts a step's wall time is split into (seconds each)."""


@dataclass(frozen=True)
class Snapshot:
    """The loop after a step (all arrays are copies; world frame, metres, radians, pixels).

    - ``sim_time_s``, ``step_index``; ``stage`` (1, 2, 3), ``stage_reason``, ``stage_forced``, ``mode``.
    - ``q`` (7,) joint positions (rad); ``qdot_applied`` (7,) the joint velocities the arm's drive
      holds (rad/s; :attr:`evservo.loop.servo.Servo.qdot_applied`, the newest command once the drive
      has latched it); ``twist_cmd`` (6,) the camera twist behind the newest command, in
      ``active_camera``'s frame.
    - ``robot_poses`` (N, 3) rows ``(x_m, y_m, yaw_rad)``; ``camera_poses`` name → ``T_world_camera``.
    - ``pipeline_result``: the last :class:`PipelineResult` (events, transitions, classes,
      clusters, histogram, AVF); ``pipeline_config``: the config it ran with (effective band).
    - ``band_us`` (τ1, τ2) in effect; ``tau_b_us`` from the last histogram.
    - ``classical``: the frame camera's features in use (one frame old) or None; ``rgb``: the last
      frame camera image (H, W, 3) uint8 or None; ``rgb_time_s`` when it was taken.
    - ``active_camera``: the camera whose features drive the arm, ``"dvs_optical"`` (stages 1–2) or
      ``"rgb_optical"`` (stage 3); ``s_px`` (4, 2) the features in use (None: none, so zero twist);
      ``feature_state``: whether they were ``"measured"`` this step, ``"bridged"`` (the estimator's
      prediction, ``LoopSettings.estimator``) or there are ``"none"``; ``s_d_px`` their s_d;
      ``s_d_px_by_source`` every source's s_d (source name → (4, 2), the keys of
      :data:`evservo.control.desired.SOURCES`).
    - ``target_px`` camera name → the tracked robot's true centre (2,) in that image (ground truth);
      ``error_px``: distance of the true centre from its desired place in the DVS image (px);
      ``lost``: the true centre is outside the active camera's image now.
    - ``event_rate_eps``: raw events per second over the last packet; ``n_events`` that packet's count;
      ``n_samples``: how many DVS samples (renders) the packet took.
    - ``rtf_steps_only``: sim seconds per wall second spent inside :meth:`~evservo.loop.ClosedLoop.step`
      since the reset (the wall clock's real-time factor, which counts what happens between steps
      too, is the run's or the app's, not the loop's); ``timing_s``: wall seconds of the last
      step per part (:data:`TIMING_PARTS`); ``timing_total_s``: summed since the reset.
    """

    sim_time_s: float
    step_index: int
    stage: int
    stage_reason: str
    stage_forced: bool
    mode: str
    q: np.ndarray
    qdot_applied: np.ndarray
    twist_cmd: np.ndarray
    robot_poses: np.ndarray
    camera_poses: dict[str, np.ndarray]
    pipeline_result: PipelineResult | None
    pipeline_config: PipelineConfig
    band_us: tuple[int, int]
    tau_b_us: float | None
    classical: ClassicalFeatures | None
    rgb: np.ndarray | None
    rgb_time_s: float | None
    active_camera: str
    s_px: np.ndarray | None
    s_d_px: np.ndarray | None
    s_d_px_by_source: dict[str, np.ndarray]
    target_px: dict[str, np.ndarray]
    error_px: float
    lost: bool
    event_rate_eps: float
    n_events: int
    n_samples: int
    rtf_steps_only: float
    timing_s: dict[str, float]
    timing_total_s: dict[str, float]
    lambda_per_s: float
    lambda_classical_per_s: float
    feature_state: str = "none"
