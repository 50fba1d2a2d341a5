"""The closed loop: robot paths → world → DVS render → sensor → pipeline → stages → IBVS → q̇ → physics.

One :meth:`ClosedLoop.step` is one control period = one DVS sample (``1 / dvs_rate_hz``):

1. physics: the arm moves for one period under the joint velocities computed at the previous
   step; the mobile robots are placed at their path pose of the new time;
2. the DVS is rendered, turned into intensity and fed to the sensor model; the sensor's events
   (one packet) go through the event pipeline;
3. at the frame camera's rate (30 Hz), and only when the classical source is needed (stage 3,
   the AVF being lost in auto mode, classical mode) or ``render_rgb`` asks for it, the frame
   camera is rendered and its four points extracted; the servo uses the frame taken one frame
   period earlier (one frame of processing latency);
4. the stage machine picks the stage and the band; the features of the stage's source give the
   IBVS camera twist (stage 1: the arm is held still; no features: zero twist), every packet in
   stage 2 and once per frame in stage 3 (held in between); the twist becomes q̇ through the
   arm's damped least squares, which also holds the camera's height and vertical axis.

The depth Z of the IBVS law is the known height of the camera above the robot's top (the plane
the features lie in). Everything is deterministic: the same scenario, settings and seed give the
same snapshots, bit for bit (timing figures aside).
"""

from __future__ import annotations

import math
import time
from dataclasses import replace

import numpy as np

from .control.arm import camera_twist_to_qdot
from .control.classical import classical_features
from .control.ibvs import IBVSConfig, ibvs_twist, interaction_matrix, limit_twist, pixels_to_normalised
from .control.kinematics import ArmKinematics
from .control.stages import StageMachine
from .desired import DesiredFeatures, default_sd_path, load_sd
from .events import DVS128, seconds_to_us
from .loop_types import TIMING_PARTS, LoopSettings, Snapshot
from .pipeline.chain import EventPipeline
from .pipeline.config import ClassifyConfig
from .sensor import DVSSensor
from .world import assets
from .world.cameras import RGB_FRAME_RATE_HZ, project_points
from .scene_setup import add_table_surround, view_pose_q
from .world.sim import World, WorldConfig

DVS, RGB = assets.DVS_FRAME, assets.RGB_FRAME
MAX_PHYSICS_DT_S = 1e-3
"""pybullet steps at most this long; a control period is split into equal steps no longer than it."""


def translation_only_twist(s, s_d, Z: float, cfg: IBVSConfig, s_dot_target=None) -> np.ndarray:
    """``v = −λ L⁺ e`` (− L⁺ ṡ_target) with only the (vx, vy) columns of the point interaction matrix."""
    L = interaction_matrix(s.reshape(-1, 2), Z)[:, :2]
    L_pinv = np.linalg.pinv(L)
    v = -cfg.lambda_per_s * (L_pinv @ (s - s_d))
    if s_dot_target is not None:
        v = v - L_pinv @ s_dot_target
    return limit_twist(np.array([v[0], v[1], 0.0, 0.0, 0.0, 0.0]), cfg.max_linear_speed_m_s, cfg.max_angular_speed_rad_s)


class ClosedLoop:
    """The whole system for one scenario. Not thread-safe: one thread steps it (the app's sim
    thread); others read :attr:`snapshot` (a frozen object) and call nothing else."""

    def __init__(self, scenario, settings: LoopSettings | None = None, sd: dict | str | None = None) -> None:
        self.scenario = scenario
        self.settings = settings if settings is not None else LoopSettings.from_scenario(scenario)
        self.dt_s = 1.0 / scenario.dvs_rate_hz
        self.frame_period_s = 1.0 / RGB_FRAME_RATE_HZ
        self._sd: dict[str, DesiredFeatures] = (
            sd if isinstance(sd, dict) else load_sd(sd or default_sd_path(scenario.robot_top)))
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

    def apply(self, settings: LoopSettings) -> None:
        """Take ``settings`` at the start of the next step (the newest call wins)."""
        if not isinstance(settings, LoopSettings):
            raise ValueError(f"apply needs a LoopSettings, got {type(settings).__name__}")
        self._pending = settings

    def force_stage(self, stage: int | None) -> None:
        """Pin stage 1, 2 or 3 now (None releases it; the machine goes on from there)."""
        self._machine.force(stage)
        self.settings = replace(self.settings, forced_stage=stage)
        self._applied_forced = stage

    def capture_sd(self, fresh_frame: bool = False) -> dict[str, DesiredFeatures]:
        """Store the features seen now as s_d (per source that has some) and return them.

        The AVF of the last packet gives the DVS s_d; the frame camera's features in use give the
        classical one (``fresh_frame``: render the frame camera now instead, without latency).
        The true target centre in each image becomes the error's reference. Raises RuntimeError
        when no source has features (move the robot under the still camera first).
        """
        got: dict[str, DesiredFeatures] = {}
        truth = self._target_px()
        avf = self._result.avf if self._result is not None else None
        if avf is not None:
            got[DVS] = DesiredFeatures(avf.points_px, truth[DVS])
        feats = self._classical
        if fresh_frame:
            feats = classical_features(self._world.render(RGB), self.settings.classical)
        if feats is not None:
            got[RGB] = DesiredFeatures(feats.points_px, truth[RGB])
        if not got:
            raise RuntimeError("capture_sd: no features to capture (no valid AVF and no frame-camera features); "
                               "hold the arm still (stage 1) while the robot moves under the camera")
        self._sd.update(got)
        self._snapshot = replace(self._snapshot, sd_px={k: v.points_px.copy() for k, v in self._sd.items()})
        return got

    def reset(self) -> Snapshot:
        """Back to the scenario's start: a fresh world, sensor, pipeline and stage machine."""
        if self._world is not None:
            self._world.close()
        sc = self.scenario
        starts = tuple((s.x_m, s.y_m, s.yaw_rad) for s in (r.state_at(0.0) for r in sc.robots))
        n_sub = max(1, math.ceil(self.dt_s / MAX_PHYSICS_DT_S - 1e-9))
        self._q_start = self._kin.home_q if sc.camera_start_xy_m is None else view_pose_q(self._kin, sc.camera_start_xy_m)
        self._world = World(WorldConfig(physics_dt_s=self.dt_s / n_sub, robot_poses=starts,
                                        home_q_rad=tuple(float(v) for v in self._q_start), robot_top=sc.robot_top,
                                        renderer=sc.renderer))
        w = self._world
        add_table_surround(w)
        self._feature_height_m = w.robot_top_height_m(sc.target_robot)  # the plane of the top, from the URDF
        self._sensor = DVSSensor(sc.sensor, DVS128, sc.seed)
        self._sensor.reset(0, w.render_intensity(DVS))
        s = self.settings
        self._pipeline = EventPipeline(s.pipeline)
        self._machine = StageMachine(s.stages)
        self._applied_forced = s.forced_stage
        if s.forced_stage is not None:
            self._machine.force(s.forced_stage)
        self._k, self._path_t = 0, 0.0
        self._qdot, self._twist = np.zeros(7), np.zeros(6)
        self._result = None
        self._frame_next_t, self._prev_frame, self._classical_from_t = 0.0, None, None
        self._band = None
        self._classical, self._rgb, self._rgb_t = None, None, None
        self._held_classical_twist, self._twist_from_frame_t = np.zeros(6), None
        self._ff_prev, self._ff_est = None, None
        self._timing_total = dict.fromkeys(TIMING_PARTS, 0.0)
        self._s_px = None
        self._snapshot = self._make_snapshot(dict.fromkeys(TIMING_PARTS, 0.0), n_events=0)
        return self._snapshot

    def close(self) -> None:
        """Release the pybullet client."""
        if self._world is not None:
            self._world.close()

    # ------------------------------------------------------------------ the step
    def step(self) -> Snapshot:
        """Advance one control period (one DVS sample) and return the new snapshot."""
        if self._pending is not None:
            self._take(self._pending)
            self._pending = None
        s, w, dt = self.settings, self._world, self.dt_s
        timing = dict.fromkeys(TIMING_PARTS, 0.0)
        clock = time.perf_counter

        t0 = clock()
        w.step(self._qdot, dt)
        self._k += 1
        t = self._k * dt
        self._path_t += s.robot_speed_scale * dt
        for i, path in enumerate(self.scenario.robots):
            st = path.state_at(self._path_t)
            w.set_robot_pose(i, st.x_m, st.y_m, st.yaw_rad)
        t1 = clock()
        image = w.render_intensity(DVS)  # linear grey, unquantised with the fast renderer
        t2 = clock()
        events = self._sensor.step(seconds_to_us(t), image)
        t3 = clock()
        self._result = self._pipeline.process(events, seconds_to_us(t) + self.scenario.sensor.latency_us)
        t4 = clock()
        timing.update(physics=t1 - t0, render_dvs=t2 - t1, sensor=t3 - t2, pipeline=t4 - t3)

        timing["render_rgb"], classical_time = self._frame_camera(t)
        t5 = clock()
        decision = self._machine.update(t, self._result, self._classical is not None)
        self._place_band(decision.band)
        self._qdot = self._command(decision.stage)
        timing["control"] = clock() - t5 + classical_time
        for k, v in timing.items():
            self._timing_total[k] += v
        self._snapshot = self._make_snapshot(timing, n_events=len(events))
        return self._snapshot

    # ------------------------------------------------------------------ helpers
    def _take(self, new: LoopSettings) -> None:
        old, self.settings = self.settings, new
        if new.forced_stage != self._applied_forced:
            self._machine.force(new.forced_stage)
            self._applied_forced = new.forced_stage
        if new.stages != old.stages:
            self._machine.reconfigure(new.stages)
        self._pipeline.reconfigure(self._effective_pipeline(self._machine_band()))

    def _machine_band(self):
        return None if self.settings.band_fixed_by_user else getattr(self, "_band", None)

    def _effective_pipeline(self, band):
        cfg = self.settings.pipeline
        if band is None:
            return cfg
        return replace(cfg, classify=ClassifyConfig(tau1_us=band[0], tau2_us=band[1]))

    def _place_band(self, band) -> None:
        self._band = band
        eff = self._effective_pipeline(self._machine_band())
        if eff != self._pipeline.config:
            self._pipeline.reconfigure(eff)

    def _frame_camera(self, t: float) -> tuple[float, float]:
        """Render and process the frame camera when a frame is due and wanted; (render s, features s)."""
        if t + 1e-9 < self._frame_next_t:
            return 0.0, 0.0
        while self._frame_next_t <= t + 1e-9:
            self._frame_next_t += self.frame_period_s
        wanted = self._machine.needs_classical or self.settings.mode == "classical" or self.settings.render_rgb
        if not wanted:
            self._prev_frame, self._classical = None, None
            return 0.0, 0.0
        c0 = time.perf_counter()
        rgb = self._world.render(RGB)
        c1 = time.perf_counter()
        prev_orientation = self._prev_frame[1].orientation_rad if self._prev_frame and self._prev_frame[1] else None
        feats = classical_features(rgb, self.settings.classical, prev_orientation)
        c2 = time.perf_counter()
        fresh = self._prev_frame is not None and t - self._prev_frame[0] <= 1.5 * self.frame_period_s
        self._classical = self._prev_frame[1] if fresh else None  # the frame of one period ago
        self._classical_from_t = self._prev_frame[0] if fresh else None
        self._prev_frame = (t, feats)
        self._rgb, self._rgb_t = rgb, t
        return c1 - c0, c2 - c1

    def _arm_config(self):
        """The arm settings, with the null-space posture held at the start pose unless one is set."""
        arm = self.settings.arm
        return arm if arm.posture_q_rad is not None else replace(arm, posture_q_rad=tuple(float(v) for v in self._q_start))

    def _depth_m(self, T_world_camera: np.ndarray) -> float:
        return float(T_world_camera[2, 3] - assets.TABLE_TOP_Z_M - self._feature_height_m)

    def _command(self, stage: int) -> np.ndarray:
        """Joint velocities for the next period from the stage's feature source."""
        s = self.settings
        self._s_px = None
        if stage == 1:
            self._twist = np.zeros(6)
            self._ff_prev = self._ff_est = None
            return np.zeros(7)
        q = self._world.joint_positions()
        source = DVS if stage == 2 else RGB
        T = self._kin.camera_pose(q, frame=source)
        Z = self._depth_m(T)
        K = self._world.intrinsics(source)
        sd = self._sd.get(source)
        if stage == 2:
            avf = self._result.avf if self._result is not None else None
            if avf is not None and sd is not None:
                self._s_px = avf.points_px
                cfg = IBVSConfig(s.lambda_per_s, True, "current", s.max_linear_speed_m_s, s.max_angular_speed_rad_s)
                sn = pixels_to_normalised(avf.points_px, K).ravel()
                sdn = pixels_to_normalised(sd.points_px, K).ravel()
                ff = self._feedforward(sn, Z) if s.feedforward else None
                twist = ibvs_twist(sn, sdn, Z, cfg, s_dot_target=ff) if s.avf_rotation else \
                    translation_only_twist(sn, sdn, Z, cfg, ff)
            else:
                twist, self._ff_prev, self._ff_est = np.zeros(6), None, None
        else:
            self._ff_prev = self._ff_est = None
            feats = self._classical
            if feats is not None and sd is not None:
                self._s_px = feats.points_px
                if self._twist_from_frame_t != self._classical_from_t:  # a new frame: new command
                    cfg = IBVSConfig(s.lambda_classical_per_s, True, "current", s.max_linear_speed_m_s,
                                     s.max_angular_speed_rad_s)
                    sn = pixels_to_normalised(feats.points_px, K).ravel()
                    sdn = pixels_to_normalised(sd.points_px, K).ravel()
                    self._held_classical_twist = ibvs_twist(sn, sdn, Z, cfg)
                    self._twist_from_frame_t = self._classical_from_t
                twist = self._held_classical_twist
            else:
                twist = np.zeros(6)
        self._twist = twist
        return camera_twist_to_qdot(self._kin, q, twist, self._arm_config(), frame=source, table_z=assets.TABLE_TOP_Z_M,
                                    desired_height_m=assets.HOME_CAMERA_HEIGHT_M)

    def _feedforward(self, sn: np.ndarray, Z: float) -> np.ndarray | None:
        """Target image velocity (normalised units per s): AVF displacement per packet minus what the
        camera's own last twist explains, low-passed with ``feedforward_smoothing_s``."""
        prev, self._ff_prev = self._ff_prev, (sn, self._twist.copy())
        if prev is None:
            return self._ff_est
        s_prev, twist_prev = prev
        raw = (sn - s_prev) / self.dt_s - interaction_matrix(s_prev.reshape(-1, 2), Z) @ twist_prev
        tau = self.settings.feedforward_smoothing_s
        a = 1.0 if tau == 0 else 1.0 - math.exp(-self.dt_s / tau)
        self._ff_est = raw if self._ff_est is None else self._ff_est + a * (raw - self._ff_est)
        return self._ff_est

    def _target_px(self) -> dict[str, np.ndarray]:
        st = self.scenario.target.state_at(self._path_t)
        point = np.array([[st.x_m, st.y_m, assets.TABLE_TOP_Z_M + self._feature_height_m]])
        out = {}
        for name in (DVS, RGB):
            uv, depth = project_points(self._world.intrinsics(name), self._world.camera_pose(name), point)
            out[name] = uv[0] if depth[0] > 0 else np.array([np.nan, np.nan])
        return out

    def _make_snapshot(self, timing: dict, n_events: int) -> Snapshot:
        w, s, m = self._world, self.settings, self._machine
        stage = m.stage
        source = RGB if stage == 3 else DVS
        truth = self._target_px()
        ref = self._sd.get(DVS)
        error = float(np.linalg.norm(truth[DVS] - ref.target_centre_px)) if ref is not None else float("nan")
        spec = w.camera_spec(source)
        u, v = truth[source]
        lost = not (0.0 <= u <= spec.width - 1 and 0.0 <= v <= spec.height - 1)  # NaN compares False: lost
        wall = sum(self._timing_total.values())
        t = self._k * self.dt_s
        res = self._result
        cfg = self._pipeline.config
        sd_src = self._sd.get(source)
        return Snapshot(
            sim_time_s=t, step_index=self._k, stage=stage, stage_reason=m.reason, stage_forced=m.forced is not None,
            mode=s.mode, q=w.joint_positions(), qdot_cmd=self._qdot.copy(), twist_cmd=self._twist.copy(),
            robot_poses=np.array([w.robot_pose(i) for i in range(len(self.scenario.robots))]),
            camera_poses={name: w.camera_pose(name) for name in (DVS, RGB)},
            pipeline_result=res, pipeline_config=cfg, band_us=(cfg.classify.tau1_us, cfg.classify.tau2_us),
            tau_b_us=None if res is None else res.tau_b_us, classical=self._classical, rgb=self._rgb,
            rgb_time_s=self._rgb_t, source=source,
            s_px=None if self._s_px is None else np.array(self._s_px, dtype=float),
            s_d_px=None if sd_src is None else sd_src.points_px.copy(),
            sd_px={k: v.points_px.copy() for k, v in self._sd.items()}, target_px=truth, error_px=error, lost=lost,
            event_rate_eps=n_events / self.dt_s, n_events=n_events, rtf=t / wall if wall > 0 else float("nan"),
            timing_s=dict(timing), timing_total_s=dict(self._timing_total),
            lambda_per_s=s.lambda_per_s, lambda_classical_per_s=s.lambda_classical_per_s,
        )
