"""The loop's servo: the stage's features → IBVS camera twist → joint velocities → the arm's drive.

Stage 1 holds the arm still. Stage 2 runs IBVS on the AVF (or the event tracker's four points,
``LoopSettings.source``) every packet; stage 3 on the frame
camera's features once per new frame (the twist is held until the next frame's features arrive).
No features: zero twist. The twist becomes q̇ by damped least squares within the joint speed limits
(:func:`evservo.control.arm.camera_twist_to_qdot`, which also holds the camera's height and axis);
the arm's drive (:mod:`evservo.control.arm_drive`) takes a new q̇ every command period and holds it.

Rotation (``LoopSettings.rotation_rule``, :mod:`evservo.control.rotation`): every source's IBVS
commands (vx, vy), and ωz too when the rule says so — under ``"gated"`` when the features' axis
confidence (``axis_confidence`` of the AVF, the tracker's result, the frame's classical features)
reaches ``axis_confidence_min``. The joint limits then scale translation and rotation apart
(``ArmControllerConfig.limit_scaling``).

Feed-forward (``LoopSettings.feedforward``), for both sources alike: the target's image velocity
measured by the source itself, low-passed with ``feedforward_smoothing_s`` — for the AVF its change
from packet to packet, for the event tracker its own velocity estimate, for the frame camera its
change from frame to frame, each less what the camera's own motion (from the arm's kinematics)
explains.

The estimator (``LoopSettings.estimator = "kalman"``), for both sources alike: each source's features
go through its own constant-velocity Kalman filter on the target's centre
(:mod:`evservo.control.target_estimate`; events every packet, the frame camera once per frame at the
frame's exposure midpoint). Its velocity replaces the low-pass as the feed-forward, and when a packet
(or a frame) has no features its prediction stands in for them for up to ``max_bridge_s``; then zero
twist, as without it. All of it goes through :meth:`Servo._estimated` and :meth:`Servo._estimated_ff`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import pinocchio as pin

from ..control.arm import twist_to_qdot_checked
from ..control.arm_drive import ArmDriveConfig, limit_acceleration
from ..control.desired import TRACKER_SD, DesiredFeatures
from ..control.ibvs import IBVSConfig, ibvs_twist, interaction_matrix, pixels_to_normalised
from ..control.rotation import commanded_dofs
from ..control.target_estimate import TargetEstimate
from ..pipeline.chain import PipelineResult
from ..world import assets
from .frame_source import FrameSource
from .settings import LoopSettings

DVS, RGB = assets.DVS_FRAME, assets.RGB_FRAME


@dataclass(frozen=True)
class ServoInput:
    """What the servo sees at one command.

    - ``t_s``: the loop's time (s); ``stage``: 1, 2 or 3, as the stage machine decided;
    - ``pipeline_result``: the packet's event features (None before the first packet);
    - ``frames``: the frame camera's features in use (stage 3);
    - ``q`` (7,) joint positions (rad); ``camera_poses``: camera name → ``T_world_camera``;
      ``depths_m``: camera name → depth of the robot's top plane (the IBVS law's Z, m);
    - ``s_d``: source name → its desired features; ``settings``: the gains, the stage 2 source and
      the arm's settings in force.
    """

    t_s: float
    stage: int
    pipeline_result: PipelineResult | None
    frames: FrameSource
    q: np.ndarray
    camera_poses: dict[str, np.ndarray]
    depths_m: dict[str, float]
    s_d: dict[str, DesiredFeatures]
    settings: LoopSettings


class Servo:
    """Commands of the loop (module docstring); ``dt_s`` is the loop's packet period (s)."""

    def __init__(self, kin, drive: ArmDriveConfig, q_start: np.ndarray, dt_s: float) -> None:
        self._kin, self._drive, self._dt = kin, drive, dt_s
        self._q_start = tuple(float(v) for v in q_start)
        self._qdot_cmd = np.zeros(7)
        self._qdot_inputs: tuple | None = None  # twist_to_qdot_checked's arguments, until the drive reads them
        self.qdot_applied = np.zeros(7)
        """What the arm's drive holds now (rad/s)."""
        self.twist = np.zeros(6)
        """The camera twist behind the newest command, in its source's camera frame (m/s, rad/s)."""
        self.s_px: np.ndarray | None = None
        self.rotating = False
        """Whether the newest command let IBVS command ωz (the rotation rule's decision)."""
        self._next_tick_s = 0.0
        self._held_frame_mid: float | None = None
        self._held_twist = np.zeros(6)
        self._held_rotating = False
        self._ff_prev: tuple[np.ndarray, np.ndarray] | None = None
        self._ff_est: dict[str, np.ndarray | None] = {DVS: None, RGB: None}
        self._arm_cache = None  # (the settings' arm, that arm with the start posture, its arrays): _arm_config
        self._ibvs_cache: dict[tuple[float, str], IBVSConfig] = {}
        self._estimates: dict[str, TargetEstimate | None] = {DVS: None, RGB: None}
        self._measured: dict[str, object] = {DVS: None, RGB: None}  # the newest measured features
        self._frame_estimated: tuple | None = None  # (frame mid, its features, their state) with the estimator
        self._now: tuple[float, dict[str, np.ndarray]] = (0.0, {})  # the command's time (s) and camera poses
        self.feature_state = "none"
        """The newest command's features: ``"measured"``, ``"bridged"`` (the estimator's prediction) or ``"none"``."""

    @property
    def qdot_cmd(self) -> np.ndarray:
        """The newest commanded joint velocities (rad/s). Resolved (the Jacobian, the damped least squares)
        when first read: the drive reads a command every ``command_period_s`` (2 ms), the loop makes one
        every packet (1 ms), so every other one was solved for nothing. Its inputs are the step's own
        immutable arrays, so a late solve gives the same command to the bit."""
        if self._qdot_inputs is not None:
            self._qdot_cmd, self._qdot_inputs = twist_to_qdot_checked(*self._qdot_inputs), None
        return self._qdot_cmd

    @qdot_cmd.setter
    def qdot_cmd(self, value: np.ndarray) -> None:
        self._qdot_cmd, self._qdot_inputs = value, None

    def latch(self, t_s: float) -> np.ndarray:
        """Latch the newest command into the drive at ``t_s`` when a drive tick is due (acceleration
        limited) and return the joint velocities the drive holds from ``t_s`` on (rad/s)."""
        if t_s >= self._next_tick_s - 1e-9:
            period = self._drive.command_period_s
            self.qdot_applied = limit_acceleration(
                self.qdot_cmd, self.qdot_applied, self._drive.accel_limits_rad_s2, period
            )
            while self._next_tick_s <= t_s + 1e-9:
                self._next_tick_s += period
        return self.qdot_applied

    def command(self, inputs: ServoInput, intrinsics: dict[str, np.ndarray]) -> None:
        """The new command from ``inputs``; ``intrinsics``: camera name → its K (px)."""
        self.s_px = None
        self.rotating = False
        stage, s = inputs.stage, inputs.settings
        self._now, self.feature_state = (inputs.t_s, inputs.camera_poses), "none"
        if stage == 1:
            self.twist = np.zeros(6)
            self._forget_feedforward()
            self.qdot_cmd = np.zeros(7)
            return
        camera = DVS if stage == 2 else RGB
        K, Z = intrinsics[camera], inputs.depths_m[camera]
        result, T_dvs = inputs.pipeline_result, inputs.camera_poses[DVS]
        if stage == 2 and s.source == "tracker":
            self._held_frame_mid, self._ff_est[RGB] = None, None
            twist = self._tracker_twist(result, K, Z, inputs.s_d.get(TRACKER_SD), T_dvs, s)
        elif stage == 2:
            self._held_frame_mid, self._ff_est[RGB] = None, None
            twist = self._avf_twist(result, K, Z, inputs.s_d.get(DVS), T_dvs, s)
        else:
            self._ff_prev, self._ff_est[DVS] = None, None
            twist = self._frame_twist(inputs.frames, K, Z, inputs.s_d.get(RGB), s)
        self.twist = twist
        if not np.isfinite(twist).all():
            raise ValueError(f"the {camera} servo's twist must be finite (vx, vy, vz, wx, wy, wz), got {twist}")
        arm, q_posture, limits = self._arm_config(s.arm)
        self._qdot_inputs = (  # camera_twist_to_qdot on the loop's own, checked arrays (solved when read)
            self._kin,
            inputs.q,
            twist,
            arm,
            camera,
            assets.TABLE_TOP_Z_M,
            assets.HOME_CAMERA_HEIGHT_M,
            inputs.camera_poses[camera],
            q_posture,
            limits,
        )

    def _avf_twist(self, result, K, Z, goal, T_dvs, s) -> np.ndarray:
        avf = self._estimated(DVS, result.avf if result is not None else None, K, Z, s)
        if avf is None or goal is None:
            self._ff_prev, self._ff_est[DVS] = None, None
            return np.zeros(6)
        self.s_px = avf.points_px
        cfg = self._ibvs_config(s.lambda_per_s, self._dofs(s, avf.axis_confidence))
        sn = pixels_to_normalised(avf.points_px, K).ravel()
        ff = self._avf_feedforward(sn, Z, T_dvs, s.feedforward_smoothing_s) if s.feedforward else None
        ff = self._estimated_ff(DVS, sn, Z, s, ff)
        return ibvs_twist(sn, pixels_to_normalised(goal.points_px, K).ravel(), Z, cfg, s_dot_target=ff)

    def _tracker_twist(self, result, K, Z, goal, T_dvs, s) -> np.ndarray:
        tracked = self._estimated(DVS, _tracked(result), K, Z, s)
        if tracked is None or tracked.points_px is None or goal is None:
            self._ff_prev, self._ff_est[DVS] = None, None
            return np.zeros(6)
        self.s_px = tracked.points_px
        cfg = self._ibvs_config(s.lambda_per_s, self._dofs(s, tracked.axis_confidence))
        sn = pixels_to_normalised(tracked.points_px, K).ravel()
        ff = None
        if s.feedforward:
            ff = self._tracker_feedforward(sn, tracked.velocity_px_s, K, Z, T_dvs, s.feedforward_smoothing_s)
        ff = self._estimated_ff(DVS, sn, Z, s, ff)
        return ibvs_twist(sn, pixels_to_normalised(goal.points_px, K).ravel(), Z, cfg, s_dot_target=ff)

    def _tracker_feedforward(self, sn, velocity_px_s, K, Z, T_dvs, tau_s) -> np.ndarray | None:
        """The tracker's own image velocity (a translation of its four points) less the camera's own
        motion since the last packet, low-passed."""
        prev, self._ff_prev = self._ff_prev, (sn, T_dvs)
        if prev is None:
            return self._ff_est[DVS]
        motion = pin.log6(pin.SE3(np.linalg.inv(prev[1]) @ T_dvs)).vector / self._dt
        image = np.tile(np.asarray(velocity_px_s, dtype=float) / np.array([K[0, 0], K[1, 1]]), 4)
        raw = image - interaction_matrix(sn.reshape(-1, 2), Z) @ motion
        return self._smooth(DVS, raw, self._dt, tau_s)

    def _avf_feedforward(self, sn, Z, T_dvs, tau_s) -> np.ndarray | None:
        """The AVF's change per packet less the camera's own motion since the last packet, low-passed."""
        prev, self._ff_prev = self._ff_prev, (sn, T_dvs)
        if prev is None:
            return self._ff_est[DVS]
        s_prev, T_prev = prev
        motion = pin.log6(pin.SE3(np.linalg.inv(T_prev) @ T_dvs)).vector / self._dt
        raw = (sn - s_prev) / self._dt - interaction_matrix(s_prev.reshape(-1, 2), Z) @ motion
        return self._smooth(DVS, raw, self._dt, tau_s)

    def _frame_twist(self, frames, K, Z, goal, s) -> np.ndarray:
        current = frames.current
        features = self._frame_features(current, K, Z, s)
        if features is None or goal is None:
            self._held_frame_mid = None
            return np.zeros(6)
        self.s_px = features.points_px
        if self._held_frame_mid != current.mid_s:  # a new frame: a new command
            cfg = self._ibvs_config(s.lambda_classical_per_s, self._dofs(s, features.axis_confidence))
            sn = pixels_to_normalised(features.points_px, K).ravel()
            ff = None
            if s.feedforward and s.estimator == "none":
                raw = frames.target_velocity(K, Z)
                ff = None if raw is None else self._smooth(RGB, raw, frames.config.period_s, s.feedforward_smoothing_s)
            ff = self._estimated_ff(RGB, sn, Z, s, ff)
            self._held_twist = ibvs_twist(sn, pixels_to_normalised(goal.points_px, K).ravel(), Z, cfg, s_dot_target=ff)
            self._held_frame_mid = current.mid_s
            self._held_rotating = self.rotating
        self.rotating = self._held_rotating
        return self._held_twist

    def _dofs(self, s: LoopSettings, axis_confidence: float | None) -> str:
        """The twist components the rotation rule commands for features of ``axis_confidence``;
        ``rotating`` records it."""
        dofs = commanded_dofs(s.rotation_rule, axis_confidence, s.axis_confidence_min)
        self.rotating = dofs == "planar"
        return dofs

    def _estimated(self, camera: str, measured, K, Z, s, t_s=None, T_measured=None):
        """The features to servo on for ``camera``: ``measured`` (an AVF, a tracker result or classical
        features; None: none) as it is without the estimator; with it, the filter takes them, or, when
        there are none, its prediction (a copy of the newest measured ones with the predicted points)
        while it may bridge. ``t_s``, ``T_measured``: when and from where they were measured (default:
        the command's time and camera pose); ``Z``: the top's depth in the camera now (m)."""
        t_now, poses = self._now
        if s.estimator == "none":
            self._estimates[camera] = self._measured[camera] = None
            self.feature_state = "none" if measured is None else "measured"
            return measured
        config = s.estimator_events if camera == DVS else s.estimator_frames
        est = self._estimates[camera]
        if est is None:
            est = self._estimates[camera] = TargetEstimate(config)
        elif est.config is not config:
            est.reconfigure(config)
        T = poses[camera] if T_measured is None else T_measured
        points = None if measured is None else measured.points_px
        out = est.observe(t_now if t_s is None else t_s, points, K, T, poses[camera][2, 3] - Z)
        if out is None:
            est.reset()
            self._measured[camera] = None
            return None
        if not est.bridged:
            self._measured[camera], self.feature_state = measured, "measured"
            return measured
        self.feature_state = "bridged"
        out.setflags(write=False)
        return replace(self._measured[camera], points_px=out, centre_px=out.mean(axis=0))

    def _estimated_ff(self, camera: str, sn, Z, s, ff):
        """The feed-forward: the estimator's target velocity as image motion with the estimator
        (:meth:`TargetEstimate.image_velocity`), else ``ff`` (the low-pass's); None without ``feedforward``."""
        if not s.feedforward:
            return None
        if s.estimator == "none" or self._estimates[camera] is None:
            return ff
        return self._estimates[camera].image_velocity(sn, Z, self._now[1][camera])

    def _frame_features(self, current, K, Z, s):
        """The frame camera's features in use: those of the newest usable frame, through the estimator
        once per frame (at its exposure midpoint and pose) when it is on."""
        if current is None:
            self._frame_estimated = None
            return None
        if s.estimator == "none":
            return self._estimated(RGB, current.features, K, Z, s)
        if self._frame_estimated is None or self._frame_estimated[0] != current.mid_s:
            feats = self._estimated(RGB, current.features, K, Z, s, current.mid_s, current.T_world_camera)
            self._frame_estimated = (current.mid_s, feats, self.feature_state)
        self.feature_state = self._frame_estimated[2]
        return self._frame_estimated[1]

    def _arm_config(self, arm):
        """``arm`` with the null-space posture held at the start pose when it names none, its posture
        target as an array and its scaled joint speed limits (rad/s): (config, q_posture, limits), built
        once per ``arm`` object (the settings' ``arm`` changes only when the settings do)."""
        if self._arm_cache is None or self._arm_cache[0] is not arm:
            cfg = arm if arm.posture_q_rad is not None else _with_posture(arm, self._q_start)
            q_posture = np.asarray(cfg.posture_q_rad, dtype=float)
            limits = cfg.speed_limit_scale * np.asarray(self._kin.velocity_limits, dtype=float)
            self._arm_cache = (arm, cfg, q_posture, limits)
        return self._arm_cache[1:]

    def _ibvs_config(self, lambda_per_s: float, dofs: str) -> IBVSConfig:
        """The IBVS law's config for gain ``lambda_per_s`` (1/s) and ``dofs``, validated once per pair."""
        key = (lambda_per_s, dofs)
        cfg = self._ibvs_cache.get(key)
        if cfg is None:
            if len(self._ibvs_cache) >= 16:  # a gain slider dragged live makes many; keep the last few
                self._ibvs_cache.clear()
            cfg = self._ibvs_cache[key] = IBVSConfig(lambda_per_s=lambda_per_s, dofs=dofs)
        return cfg

    def _smooth(self, source: str, raw: np.ndarray, dt_s: float, tau_s: float) -> np.ndarray:
        """First-order low-pass of ``source``'s target-velocity estimate (time constant ``tau_s``)."""
        a = 1.0 if tau_s == 0 else 1.0 - math.exp(-dt_s / tau_s)
        est = self._ff_est[source]
        self._ff_est[source] = raw if est is None else est + a * (raw - est)
        return self._ff_est[source]

    def _forget_feedforward(self) -> None:
        self._ff_prev = None
        self._ff_est = {DVS: None, RGB: None}
        self._estimates, self._measured = {DVS: None, RGB: None}, {DVS: None, RGB: None}
        self._frame_estimated = None


def _tracked(result):
    """The tracker's result of ``result`` when it holds a tracked cluster's points, else None."""
    tracked = result.tracker if result is not None else None
    return tracked if tracked is not None and tracked.points_px is not None else None


def _with_posture(arm, q_start):
    """The arm settings with the null-space posture held at the start pose."""
    return replace(arm, posture_q_rad=q_start)
