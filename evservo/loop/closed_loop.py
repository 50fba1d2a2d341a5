"""The closed loop: robot paths → world → DVS renders → sensor → pipeline → stages → IBVS → q̇ → physics.

One :meth:`ClosedLoop.step` is one DVS packet, ``1 / dvs_rate_hz`` (1 ms by default), the control
period of stages 1–2:

1. physics: the arm moves under the command its drive holds (a new command is taken every
   ``arm_drive.command_period_s``; :mod:`evservo.loop.arm_motion`); the mobile robots are placed on
   their paths;
2. the DVS samples the scene ``n`` times over the packet (:mod:`evservo.sensor.sampling`: finer when
   the image moves fast), each sample a render at the interpolated camera pose and the robots' path
   poses of that instant; the sensor's events of the packet go through the event pipeline;
3. the frame camera, when its features are needed (stage 3, the AVF being lost in auto mode, the
   classical mode) or ``render_rgb`` asks for it, exposes its frames with motion blur and hands
   their features over once its pipeline's delay has passed (:mod:`evservo.loop.frame_source`);
4. the stage machine picks the stage and the band; the stage's features give the IBVS camera
   twist (stage 1: the arm is held still; no features: zero twist), every packet in stage 2 and
   once per new frame in stage 3 (held in between); the twist becomes q̇ through the arm's damped
   least squares within the PA10's joint speed limits (:mod:`evservo.loop.servo`).

The depth Z of the IBVS law is the known height of the camera above the robot's top. Everything is
deterministic: the same scenario, settings and seed give the same snapshots, bit for bit (timing
figures aside).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from ..control.classical import classical_features
from ..control.desired import TRACKER_SD, DesiredFeatures, default_sd_path, load_sd
from ..control.kinematics import ArmKinematics, view_pose_q
from ..control.stages import StageMachine
from ..events import DVS128, concatenate, empty_events, seconds_to_us
from ..pipeline.chain import EventPipeline
from ..pipeline.config import ClassifyConfig
from ..pipeline.tracker_config import TrackerConfig
from ..sensor import DVSSensor
from ..sensor.sampling import samples_per_packet
from ..world import assets
from ..world.sim import World, WorldConfig
from ..world.surround import add_table_surround
from .arm_motion import MAX_PHYSICS_DT_S, ArmMotion  # noqa: F401 (MAX_PHYSICS_DT_S: part of the face)
from .frame_source import FrameSource
from .image_motion import MotionProbe, robot_probe_points
from .pose_interp import interpolate_pose
from .servo import Servo, ServoInput
from .settings import LoopSettings
from .snapshot import TIMING_PARTS, Snapshot
from .step_timer import StepTimer
from .world_bounds import check_within_world

DVS, RGB = assets.DVS_FRAME, assets.RGB_FRAME
STILL_PX = 1e-6
"""Image motion (px) below which a packet's scene counts as unchanged and is not rendered again: it
changes a pixel's intensity by about a millionth of the contrast of an edge, far below any threshold."""


class ClosedLoop:
    """The whole system for one scenario. Not thread-safe: one thread steps it (the app's sim
    thread); others read :attr:`snapshot` (a frozen object) and call nothing else."""

    def __init__(
        self,
        scenario,
        settings: LoopSettings | None = None,
        sd: dict | str | None = None,
        dvs_when_idle: bool = True,
    ) -> None:
        self.scenario = scenario
        self.dvs_when_idle = dvs_when_idle
        """Simulate the DVS (render, sensor, pipeline) while no stage needs its events (mode classical):
        True (default) keeps its image and events for display and the trace; False skips that work (the
        race's frame-camera arm, whose panel shows the frame camera only). Its packets are then empty and
        the pipeline does not run (no pipeline result); when the DVS is needed again it starts afresh:
        its references at the image of that moment, no events in that packet (:meth:`DVSSensor.reset`)."""
        self.settings = settings if settings is not None else scenario.settings
        self.dt_s = 1.0 / scenario.dvs_rate_hz
        self._sd: dict[str, DesiredFeatures] = (
            sd if isinstance(sd, dict) else load_sd(sd or default_sd_path(scenario.robot_top))
        )
        self._s_d_px_by_source = _frozen_points(self._sd)
        self._kin = ArmKinematics()
        self._world: World | None = None
        self._pending: LoopSettings | None = None
        self.reset()

    # ------------------------------------------------------------------ public API
    @property
    def snapshot(self) -> Snapshot:
        """The state after the latest step (or the reset)."""
        return self._snapshot

    @property
    def sd(self) -> dict[str, DesiredFeatures]:
        """The desired features in use, per source."""
        return dict(self._sd)

    @property
    def world(self) -> World:
        return self._world

    @property
    def dvs_samples(self) -> int:
        """DVS samples (renders fed to the sensor model) since the reset."""
        return self._sensor.samples

    @property
    def frame_source(self) -> FrameSource:
        """The frame camera's exposures and features."""
        return self._frames

    def apply(self, settings: LoopSettings) -> None:
        """Take ``settings`` at the start of the next step (the newest call wins)."""
        if not isinstance(settings, LoopSettings):
            raise ValueError(f"apply needs a LoopSettings, got {type(settings).__name__}")
        check_within_world(self.scenario, settings)
        self._pending = settings

    def force_stage(self, stage: int | None) -> None:
        """Pin stage 1, 2 or 3 now (None releases it; the machine goes on from there)."""
        self._machine.force(stage)
        self.settings = replace(self.settings, forced_stage=stage)
        self._applied_forced = stage

    def capture_sd(self, fresh_frame: bool = False) -> dict[str, DesiredFeatures]:
        """Store the features seen now as s_d (per source that has some) and return them.

        The AVF of the last packet gives the DVS s_d, the event tracker's points (when it runs) the
        tracker's; the frame camera's features in use give the classical one (``fresh_frame``: render
        the frame camera now instead, no blur, no delay). The true target centre in each image becomes
        the error's reference. Raises RuntimeError when no source has features (move the robot under
        the still camera first).
        """
        got: dict[str, DesiredFeatures] = {}
        truth = self._target_px()
        avf = self._result.avf if self._result is not None else None
        if avf is not None:
            got[DVS] = DesiredFeatures(avf.points_px, truth[DVS])
        tracked = self._result.tracker if self._result is not None else None
        if tracked is not None and tracked.points_px is not None:
            got[TRACKER_SD] = DesiredFeatures(tracked.points_px, truth[DVS])
        feats = self._frames.current.features if self._frames.current is not None else None
        if fresh_frame:
            feats = classical_features(self._world.render(RGB), self.settings.classical)
        if feats is not None:
            got[RGB] = DesiredFeatures(feats.points_px, truth[RGB])
        if not got:
            raise RuntimeError(
                "capture_sd: no features to capture (no valid AVF and no frame-camera features); "
                "hold the arm still (stage 1) while the robot moves under the camera"
            )
        self._sd.update(got)
        self._s_d_px_by_source = _frozen_points(self._sd)
        self._snapshot = replace(self._snapshot, s_d_px_by_source=self._s_d_px_by_source)
        return got

    def reset(self) -> Snapshot:
        """Back to the scenario's start: a fresh world, sensor, pipeline, stage machine and servo."""
        if self._world is not None:
            self._world.close()
        sc, s = self.scenario, self.settings
        self._poses = [(st.x_m, st.y_m, st.yaw_rad) for st in (r.state_at(0.0) for r in sc.robots)]
        period = sc.arm_drive.command_period_s
        ratio = period / self.dt_s
        chunk = period if abs(ratio - round(ratio)) < 1e-9 and round(ratio) >= 1 else self.dt_s
        self._q_start = (
            self._kin.home_q if sc.camera_start_xy_m is None else view_pose_q(self._kin, sc.camera_start_xy_m)
        )
        self._world = World(
            WorldConfig(
                physics_dt_s=ArmMotion.physics_dt_s(chunk),
                robot_poses=tuple(self._poses),
                home_q_rad=tuple(float(v) for v in self._q_start),
                robot_top=sc.robot_top,
                renderer=sc.renderer,
            )
        )
        w = self._world
        add_table_surround(w)
        self._K = {name: w.intrinsics(name) for name in (DVS, RGB)}
        self._feature_height_m = w.robot_top_height_m(sc.target_robot)  # the plane of the top, from the URDF
        self._target_z_m = assets.TABLE_TOP_Z_M + self._feature_height_m
        points = [robot_probe_points(w, i) for i in range(len(sc.robots))]
        self._probe = {
            name: MotionProbe(w.intrinsics(name), (w.camera_spec(name).width, w.camera_spec(name).height), points)
            for name in (DVS, RGB)
        }
        self._q = w.joint_positions()
        self._T = self._kin.camera_poses(self._q)
        self._sensor = DVSSensor(sc.sensor, DVS128, sc.seed)
        self._dvs_image = w.render_intensity(DVS)
        self._sensor.reset(0, self._dvs_image)  # checks the renderer's image once
        self._trusted_images = self._dvs_image.dtype == np.float64 and self._dvs_image.flags.c_contiguous
        self._effective = None  # (settings, band, the effective PipelineConfig): _effective_pipeline's last
        self._pipeline = EventPipeline(self._effective_pipeline(None))
        self._machine = StageMachine(s.stages, s.mode, s.source)
        self._applied_forced = s.forced_stage
        if s.forced_stage is not None:
            self._machine.force(s.forced_stage)
        self._frames = FrameSource(sc.frame_camera, self.dt_s)
        self._rgb_state = None  # (camera pose, robot poses) of the frame camera's last sub-render
        self._servo = Servo(self._kin, sc.arm_drive, self._q_start, self.dt_s)
        self._timer = StepTimer()
        self._arm = ArmMotion(w, self._latch, chunk)
        self._k, self._path_t = 0, 0.0
        self._result = None
        self._band = None
        self._timing_total = dict.fromkeys(TIMING_PARTS, 0.0)
        self._snapshot = self._make_snapshot(dict.fromkeys(TIMING_PARTS, 0.0), n_events=0, n_samples=0)
        return self._snapshot

    def close(self) -> None:
        """Release the pybullet client."""
        if self._world is not None:
            self._world.close()

    # ------------------------------------------------------------------ the step
    def step(self) -> Snapshot:
        """Advance one packet (one control period of stages 1–2) and return the new snapshot."""
        if self._pending is not None:
            self._take(self._pending)
            self._pending = None
        s, dt = self.settings, self.dt_s
        self._timer = timer = StepTimer()

        with timer.part("physics"):  # 1. the arm under the drive's command, the robots on their paths
            t0 = self._k * dt
            poses0, T0 = self._poses, self._T[DVS]
            self._k += 1
            t1 = self._k * dt
            path_t0 = self._path_t
            self._path_t += s.robot_speed_scale * dt
            self._poses = self._place_robots(self._path_t)
            self._q = self._arm.advance_to(t1)
            self._T = self._kin.camera_poses(self._q)

        if self.dvs_when_idle or s.mode != "classical":  # 2. the DVS's packet and its pipeline
            events, n_samples = self._sample_dvs(t0, t1, path_t0, poses0, T0, timer)
            with timer.part("pipeline"):
                self._result = self._pipeline.process(
                    events, seconds_to_us(t1) + self.scenario.sensor.latency_us, validated=True
                )
        else:  # the DVS is off: no packet, no pipeline result; it starts afresh when it is needed again
            events, n_samples = empty_events(), 0
            self._dvs_image = self._result = None

        self._frame_camera(t1, timer)  # 3. the frame camera, when its features are wanted
        with timer.part("control"):  # 4. the stage and the band; the stage's features → IBVS → q̇
            frames = self._frames
            decision = self._machine.update(
                t1, self._result, frames.current is not None and frames.current.features is not None
            )
            self._place_band(decision.band)
            inputs = ServoInput(
                t_s=t1,
                stage=decision.stage,
                pipeline_result=self._result,
                frames=frames,
                q=self._q,
                camera_poses=self._T,
                depths_m=self._depths(),
                s_d=self._sd,
                settings=s,
            )
            self._servo.command(inputs, self._K)

        for key, value in timer.seconds.items():
            self._timing_total[key] += value
        self._snapshot = self._make_snapshot(timer.seconds, n_events=len(events), n_samples=n_samples)
        return self._snapshot

    # ------------------------------------------------------------------ helpers
    def _latch(self, t_s: float):
        """The servo's latch, for the arm's drive: timed as ``control`` (inside ``physics``), since it
        solves the newest command when the drive reads it (:attr:`Servo.qdot_cmd`)."""
        with self._timer.part("control"):
            return self._servo.latch(t_s)

    def _place_robots(self, path_t: float) -> list[tuple[float, float, float]]:
        """Put every mobile robot in the world where its path is at path time ``path_t`` (s); their poses."""
        out = []
        for i, path in enumerate(self.scenario.robots):
            st = path.state_at(path_t)
            self._world.set_robot_pose(i, st.x_m, st.y_m, st.yaw_rad)
            out.append((st.x_m, st.y_m, st.yaw_rad))
        return out

    def _sample_dvs(self, t0: float, t1: float, path_t0: float, poses0, T0, timer: StepTimer) -> tuple[np.ndarray, int]:
        """The packet's events from ``n`` renders over ``(t0, t1]``; (events, n).

        When nothing in view moved over the packet (less than :data:`STILL_PX`), the scene is the
        one rendered last, so that image is sampled again instead of rendering it anew."""
        sc, w = self.scenario, self._world
        if self._dvs_image is None:  # after a time without the DVS (dvs_when_idle): it starts now, no events
            with timer.part("render_dvs"):
                self._dvs_image = w.render_intensity(DVS, self._T[DVS])
            self._sensor.reset(seconds_to_us(t1), self._dvs_image)
            return empty_events(), 0
        with timer.part("render_dvs"):
            moved = self._probe[DVS].displacement_px(T0, poses0, self._T[DVS], self._poses)
            n = samples_per_packet(moved, t1 - t0, sc.dvs_sampling)
        packets = []
        for j in range(1, n + 1):
            f = j / n
            with timer.part("render_dvs"):
                if moved < STILL_PX:
                    image = self._dvs_image
                elif j < n:
                    self._place_robots(path_t0 + f * (self._path_t - path_t0))
                    image = w.render_intensity(DVS, interpolate_pose(T0, self._T[DVS], f))
                else:
                    if n > 1:
                        self._place_robots(self._path_t)
                    image = w.render_intensity(DVS, self._T[DVS])
                self._dvs_image = image
            with timer.part("sensor"):
                t_us = seconds_to_us(t0 + f * (t1 - t0))
                packets.append(self._sensor.step(t_us, image, trusted=self._trusted_images))
        return (packets[0] if n == 1 else concatenate(packets)), n

    def _frame_camera(self, t: float, timer: StepTimer) -> None:
        """Expose the frame camera when its features are wanted (renders: ``render_rgb``; the rest,
        feature extraction, counts as ``control``)."""
        wanted = self._machine.needs_classical or self.settings.mode == "classical" or self.settings.render_rgb
        if not wanted:
            self._frames.idle(t)
            self._rgb_state = None
            return
        T = self._T[RGB]

        def render():
            with timer.part("render_rgb"):
                return self._world.render(RGB, T)

        with timer.part("control"):
            moved = (
                math.inf
                if self._rgb_state is None
                else self._probe[RGB].displacement_px(*self._rgb_state, T, self._poses)
            )
            if self._frames.observe(t, moved, render, T, self.settings.classical):
                self._rgb_state = (T, list(self._poses))

    def _depths(self) -> dict[str, float]:
        """Depth (m) of the robot's top plane in each camera (the IBVS law's Z)."""
        top = assets.TABLE_TOP_Z_M + self._feature_height_m
        return {name: float(T[2, 3] - top) for name, T in self._T.items()}

    def _take(self, new: LoopSettings) -> None:
        old, self.settings = self.settings, new
        if new.forced_stage != self._applied_forced:
            self._machine.force(new.forced_stage)
            self._applied_forced = new.forced_stage
        if new.stages != old.stages or new.mode != old.mode or new.source != old.source:
            self._machine.reconfigure(new.stages, new.mode, new.source)
        self._pipeline.reconfigure(self._effective_pipeline(self._machine_band()))

    def _machine_band(self):
        return None if self.settings.stages.band_fixed_by_user else self._band

    def _effective_pipeline(self, band):
        """The user's pipeline with the machine's band (None: the user's own), the tracker run when
        it is stage 2's source. Built (and its configs validated) only when the settings object or
        the band changed since the last call; otherwise the same object as last time."""
        s = self.settings
        if self._effective is not None and self._effective[0] is s and self._effective[1] == band:
            return self._effective[2]
        cfg = s.pipeline
        if s.source == "tracker" and cfg.tracker is None:
            cfg = replace(cfg, tracker=TrackerConfig())
        if band is not None:
            cfg = replace(cfg, classify=ClassifyConfig(tau1_us=band[0], tau2_us=band[1]))
        self._effective = (s, band, cfg)
        return cfg

    def _place_band(self, band) -> None:
        self._band = band
        eff = self._effective_pipeline(self._machine_band())
        if eff is not self._pipeline.config and eff != self._pipeline.config:
            self._pipeline.reconfigure(eff)

    def _target_px(self) -> dict[str, np.ndarray]:
        """The tracked robot's true centre (its top's centre) in each camera's image (px; NaN behind)."""
        x, y, _ = self._poses[self.scenario.target_robot]
        return {name: _project_point(self._T[name], self._K[name], x, y, self._target_z_m) for name in (DVS, RGB)}

    def _make_snapshot(self, timing: dict, n_events: int, n_samples: int) -> Snapshot:
        s, m, sv = self.settings, self._machine, self._servo
        stage = m.stage
        camera = RGB if stage == 3 else DVS
        truth = self._target_px()
        ref = self._sd.get(DVS)
        error = float(np.linalg.norm(truth[DVS] - ref.target_centre_px)) if ref is not None else float("nan")
        spec = self._world.camera_spec(camera)
        u, v = truth[camera]
        lost = not (0.0 <= u <= spec.width - 1 and 0.0 <= v <= spec.height - 1)  # NaN compares False: lost
        wall = sum(self._timing_total.values())
        t = self._k * self.dt_s
        res = self._result
        cfg = self._pipeline.config
        sd_src = self._sd.get(RGB if stage == 3 else (TRACKER_SD if s.source == "tracker" else DVS))
        frame = self._frames.current
        return Snapshot(
            sim_time_s=t,
            step_index=self._k,
            stage=stage,
            stage_reason=m.reason,
            stage_forced=m.forced is not None,
            mode=s.mode,
            q=self._q,  # a fresh array per step, never changed in place: shared, not copied
            qdot_applied=sv.qdot_applied,
            twist_cmd=sv.twist,
            robot_poses=np.array(self._poses, dtype=float).reshape(-1, 3),
            camera_poses=dict(self._T),
            pipeline_result=res,
            pipeline_config=cfg,
            band_us=(cfg.classify.tau1_us, cfg.classify.tau2_us),
            tau_b_us=None if res is None else res.tau_b_us,
            classical=None if frame is None else frame.features,
            rgb=None if frame is None else frame.image,
            rgb_time_s=None if frame is None else frame.mid_s,
            active_camera=camera,
            s_px=None if sv.s_px is None else np.asarray(sv.s_px, dtype=float),
            s_d_px=None if sd_src is None else np.asarray(sd_src.points_px),
            s_d_px_by_source=self._s_d_px_by_source,
            target_px=truth,
            error_px=error,
            lost=lost,
            event_rate_eps=n_events / self.dt_s,
            n_events=n_events,
            n_samples=n_samples,
            rtf_steps_only=t / wall if wall > 0 else float("nan"),
            timing_s=dict(timing),
            timing_total_s=dict(self._timing_total),
            lambda_per_s=s.lambda_per_s,
            lambda_classical_per_s=s.lambda_classical_per_s,
            feature_state=sv.feature_state if stage != 1 else "none",
        )


def _frozen_points(sd: dict[str, DesiredFeatures]) -> dict[str, np.ndarray]:
    """Read-only copies of each source's s_d points (px), shared by every snapshot until s_d changes."""
    out = {}
    for name, d in sd.items():
        a = np.array(d.points_px, dtype=float)
        a.setflags(write=False)
        out[name] = a
    return out


def _project_point(T: np.ndarray, K: np.ndarray, x: float, y: float, z: float) -> np.ndarray:
    """Pixel (2,) of the world point (x, y, z) m in the camera at ``T`` (``T_world_camera``) with
    intrinsics ``K`` (zero skew); NaN when it is not in front. In floats, the same operations in the
    same order as numpy's ``Rᵀ (p − t)`` (a transposed view's product sums from 0.0, term by term) and
    ``K[:2, :2] · (X/Z, Y/Z) + K[:2, 2]``, at a tenth of the cost."""
    d0, d1, d2 = x - T[0, 3], y - T[1, 3], z - T[2, 3]
    cz = ((0.0 + T[0, 2] * d0) + T[1, 2] * d1) + T[2, 2] * d2
    if not cz > 0:
        return np.array([np.nan, np.nan])
    cx = ((0.0 + T[0, 0] * d0) + T[1, 0] * d1) + T[2, 0] * d2
    cy = ((0.0 + T[0, 1] * d0) + T[1, 1] * d1) + T[2, 1] * d2
    a, b = cx / cz, cy / cz
    return np.array([(K[0, 0] * a + K[0, 1] * b) + K[0, 2], (K[1, 0] * a + K[1, 1] * b) + K[1, 2]])
