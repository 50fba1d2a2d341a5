"""A scenario: who moves where, seen by which sensor, and the loop settings a run starts with.

A :class:`Scenario` is plain frozen data; :class:`evservo.loop.ClosedLoop` runs it. The built-ins
are in :mod:`evservo.loop.builtin_scenarios`; TOML files load through :mod:`evservo.loop.scenario_toml`
(schema in ``docs/scenarios.md``).

Positions are in the world frame (z up, metres) on the table top. In the arm's home pose the DVS
looks straight down at :data:`DVS_HOME_VIEW_XY_M`; its image x (right) is world −y and its image y
(down) is world −x, so a robot heading ``-90°`` (world −y) crosses the image to the right.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

from ..control.arm_drive import ArmDriveConfig
from ..sensor import SensorConfig
from ..sensor.sampling import DVSSamplingConfig
from ..world.assets import ROBOT_TOPS, TABLE_CENTER_XY_M, TABLE_SIZE_XY_M
from ..world.frame_camera import FrameCameraConfig
from ..world.paths import RobotPath
from ..world.renderers import RENDERERS
from .overrides import SPEED_KEY, override_scenario
from .settings import LoopSettings
from .world_bounds import check_within_world

DVS_PACKET_RATE_HZ = 1000.0
"""1 kHz: DVS drivers hand over 1 ms packets (libcaer, jAER), so the event stages control every 1 ms."""
MAX_DVS_RATE_HZ = 10_000.0
"""The finest packet the loop takes (0.1 ms; the DVS model samples at most every 0.1 ms too)."""

DVS_HOME_VIEW_XY_M = (0.65, -0.03)
"""Where the DVS's optical axis meets the table in the home pose (the cameras sit 6 cm apart
across the flange, centred over (0.65, 0)); a test checks it against the world."""

VIEW_LIMITS_XY_M = (0.30, 0.70, -0.45, 0.45)
"""Where the DVS's view centre may start (x_min, x_max, y_min, y_max in m): the region the arm
reaches at the home height with the camera looking straight down."""


MAX_DURATION_S = 3600.0
"""Longest scenario (simulated s). An assumption: an hour of simulated time is about an hour of wall
time at the loop's real-time factor here (``evservo bench loop``) and a trace of 450,000 rows at
125 Hz, far beyond the built-ins' 2–9 s; a longer study is a sweep of shorter runs."""


def _on_table(x: float, y: float) -> bool:
    """Whether world point (x, y) (m) lies on the table top (:mod:`evservo.world.assets`)."""
    (cx, cy), (sx, sy) = TABLE_CENTER_XY_M, TABLE_SIZE_XY_M
    return abs(x - cx) <= sx / 2 and abs(y - cy) <= sy / 2


def _check(ok: bool, name: str, rule: str, value) -> None:
    if not ok:
        raise ValueError(f"Scenario.{name} must be {rule}, got {value!r}")


def _num(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


@dataclass(frozen=True)
class Scenario:
    """One experiment.

    - ``robots``: the mobile robots' paths (1..8); ``target_robot`` is the one the arm tracks and
      the one whose true centre the error and the loss are judged on.
    - ``duration_s``: simulated time of a headless run. ``seed``: seeds the sensor's noise and
      mismatch (the only randomness).
    - ``dvs_rate_hz``: the DVS packet rate = control rate of stages 1–2 (Hz; 1 kHz by default,
      :data:`DVS_PACKET_RATE_HZ`); ``dvs_sampling``: how finely the scene is sampled within a packet.
    - ``camera_start_xy_m``: where the DVS looks straight down at the start (world x, y, m; the arm
      is placed there at the home height and orientation), or None for the home pose's
      :data:`DVS_HOME_VIEW_XY_M`.
    - ``sensor``: the DVS128 model's parameters; ``frame_camera``: the conventional camera's pipeline
      (frame rate, exposure, delay); ``arm_drive``: the PA10's command cycle and acceleration limits;
      ``renderer``: what draws both cameras' images (one of ``evservo.world.sim.RENDERERS``).
    - ``robot_top``: the mobile robots' top, one of :data:`~evservo.world.assets.ROBOT_TOPS`:
      ``"two_tone"`` (default; front half white, back half black) or ``"textured"`` (two 5 mm
      lines, at the front edge and the mid-line, on filler regions; it has its own default s_d).
    - ``settings``: the live tunables a run starts with (mode, gains, pipeline, stages, …).
    """

    name: str
    robots: tuple[RobotPath, ...]
    duration_s: float
    description: str = ""
    seed: int = 0
    target_robot: int = 0
    dvs_rate_hz: float = DVS_PACKET_RATE_HZ
    camera_start_xy_m: tuple[float, float] | None = None
    sensor: SensorConfig = field(default_factory=SensorConfig)
    dvs_sampling: DVSSamplingConfig = field(default_factory=DVSSamplingConfig)
    frame_camera: FrameCameraConfig = field(default_factory=FrameCameraConfig)
    arm_drive: ArmDriveConfig = field(default_factory=ArmDriveConfig)
    renderer: str = RENDERERS[0]
    robot_top: str = "two_tone"
    settings: LoopSettings = field(default_factory=LoopSettings)

    def __post_init__(self) -> None:
        _check(isinstance(self.name, str) and bool(self.name), "name", "a non-empty string", self.name)
        object.__setattr__(self, "robots", tuple(self.robots))
        _check(1 <= len(self.robots) <= 8, "robots", "1..8 robot paths", len(self.robots))
        for i, r in enumerate(self.robots):
            _check(isinstance(r, RobotPath), f"robots[{i}]", "a RobotPath", r)
        _check(
            _num(self.duration_s) and 0 < self.duration_s <= MAX_DURATION_S,
            "duration_s",
            f"> 0 and at most {MAX_DURATION_S:g} s (MAX_DURATION_S; run longer studies as several runs)",
            self.duration_s,
        )
        (cx, cy), (sx, sy) = TABLE_CENTER_XY_M, TABLE_SIZE_XY_M
        for i, r in enumerate(self.robots):
            _check(
                _on_table(r.start_x_m, r.start_y_m),
                f"robots[{i}] start (start_x_m, start_y_m)",
                f"on the table top, x {cx - sx / 2:g}..{cx + sx / 2:g} m and y {cy - sy / 2:g}..{cy + sy / 2:g} m",
                (r.start_x_m, r.start_y_m),
            )
        _check(
            isinstance(self.seed, int) and not isinstance(self.seed, bool) and self.seed >= 0,
            "seed",
            "an integer >= 0",
            self.seed,
        )
        _check(
            isinstance(self.target_robot, int) and 0 <= self.target_robot < len(self.robots),
            "target_robot",
            f"an index in 0..{len(self.robots) - 1}",
            self.target_robot,
        )
        _check(
            _num(self.dvs_rate_hz) and 10 <= self.dvs_rate_hz <= 10_000,
            "dvs_rate_hz",
            "in [10, 10000] Hz",
            self.dvs_rate_hz,
        )
        if self.camera_start_xy_m is not None:
            xy = tuple(self.camera_start_xy_m)
            _check(len(xy) == 2 and all(_num(v) for v in xy), "camera_start_xy_m", "two numbers (x_m, y_m)", xy)
            lo_x, hi_x, lo_y, hi_y = VIEW_LIMITS_XY_M
            _check(
                lo_x <= xy[0] <= hi_x and lo_y <= xy[1] <= hi_y,
                "camera_start_xy_m",
                f"inside x {lo_x}..{hi_x}, y {lo_y}..{hi_y} m (where the arm reaches at the home height)",
                xy,
            )
            object.__setattr__(self, "camera_start_xy_m", (float(xy[0]), float(xy[1])))
        _check(self.robot_top in ROBOT_TOPS, "robot_top", f"one of {ROBOT_TOPS}", self.robot_top)
        for name, cls in (
            ("sensor", SensorConfig),
            ("dvs_sampling", DVSSamplingConfig),
            ("frame_camera", FrameCameraConfig),
            ("arm_drive", ArmDriveConfig),
        ):
            _check(isinstance(getattr(self, name), cls), name, f"a {cls.__name__}", getattr(self, name))
        _check(self.renderer in RENDERERS, "renderer", f"one of {RENDERERS}", self.renderer)
        _check(isinstance(self.settings, LoopSettings), "settings", "a LoopSettings", self.settings)
        check_within_world(self)

    @property
    def target(self) -> RobotPath:
        """The path of the robot the arm tracks."""
        return self.robots[self.target_robot]

    def with_settings(self, **changes) -> Scenario:
        """A copy whose starting :class:`LoopSettings` have ``changes`` (field names of LoopSettings)."""
        return override_scenario(self, {f"settings.{k}": v for k, v in changes.items()})

    def with_overrides(
        self,
        *,
        mode: str | None = None,
        source: str | None = None,
        speed_m_s: float | None = None,
        seed: int | None = None,
        duration_s: float | None = None,
        lambda_per_s: float | None = None,
        lambda_classical_per_s: float | None = None,
        feedforward: bool | None = None,
        dvs_rate_hz: float | None = None,
        frame_rate_hz: float | None = None,
        frame_delay_s: float | None = None,
        renderer: str | None = None,
        rotation_rule: str | None = None,
        axis_confidence_min: float | None = None,
        limit_scaling: str | None = None,
        estimator: str | None = None,
        estimator_sigma_px: float | None = None,
        estimator_sigma_classical_px: float | None = None,
        estimator_accel_psd_m2_s3: float | None = None,
        estimator_max_bridge_s: float | None = None,
        tracked_min_age_taus: float | None = None,
    ) -> Scenario:
        """A copy with the command line's overrides (None: unchanged), through
        :func:`evservo.loop.overrides.override_scenario` like every other override. ``speed_m_s``: see
        :meth:`with_speed`. ``frame_rate_hz`` and ``frame_delay_s`` change the frame camera's pipeline
        (the exposure is kept, shortened to one frame period when the new rate needs it).
        ``rotation_rule``, ``axis_confidence_min``: the settings' rotation rule and its threshold;
        ``limit_scaling``: the arm's (``settings.arm.limit_scaling``). ``estimator``
        and its parameters (:class:`~evservo.control.estimator.EstimatorConfig`): ``estimator_sigma_px``
        the event features' σ (DVS px), ``estimator_sigma_classical_px`` the frame camera's (its px); the
        process noise and the bridge set both sensors' alike. ``tracked_min_age_taus``: the event tracker's
        (:class:`~evservo.pipeline.tracker_config.TrackerConfig`; its defaults for the rest when the
        scenario names no tracker config)."""
        given = {
            "seed": seed,
            "duration_s": duration_s,
            "dvs_rate_hz": dvs_rate_hz,
            "renderer": renderer,
            "mode": mode,
            "source": source,
            "lambda_per_s": lambda_per_s,
            "lambda_classical_per_s": lambda_classical_per_s,
            "feedforward": feedforward,
            "frame_camera.delay_s": frame_delay_s,
            "rotation_rule": rotation_rule,
            "axis_confidence_min": axis_confidence_min,
            "arm.limit_scaling": limit_scaling,
            "estimator": estimator,
            "estimator_events.sigma_px": estimator_sigma_px,
            "estimator_frames.sigma_px": estimator_sigma_classical_px,
            SPEED_KEY: speed_m_s,
        }
        for table in ("estimator_events", "estimator_frames"):
            given[f"{table}.accel_psd_m2_s3"] = estimator_accel_psd_m2_s3
            given[f"{table}.max_bridge_s"] = estimator_max_bridge_s
        changes = {k: v for k, v in given.items() if v is not None}
        if tracked_min_age_taus is not None:
            from ..pipeline.tracker_config import TrackerConfig

            tracker = self.settings.pipeline.tracker or TrackerConfig()
            changes["pipeline.tracker"] = replace(tracker, tracked_min_age_taus=tracked_min_age_taus)
        if frame_rate_hz is not None:
            if not (_num(frame_rate_hz) and frame_rate_hz > 0):
                raise ValueError(f"frame_rate_hz must be > 0 (Hz), got {frame_rate_hz!r}")
            changes["frame_camera.frame_rate_hz"] = frame_rate_hz
            changes["frame_camera.exposure_s"] = min(self.frame_camera.exposure_s, 1.0 / frame_rate_hz)
        return override_scenario(self, changes)

    def with_speed(self, speed_m_s: float) -> Scenario:
        """A copy whose tracked robot's top speed is ``speed_m_s`` (m/s); every robot's speeds scale by
        the same factor (their ratio is kept)."""
        top = self.target.max_speed_m_s
        if not (_num(speed_m_s) and speed_m_s > 0):
            raise ValueError(f"speed_m_s must be > 0 (m/s), got {speed_m_s!r}")
        if top <= 0:
            raise ValueError(f"scenario {self.name!r}: the target robot never moves, so its speed cannot be set")
        return replace(self, robots=tuple(r.with_speed_scale(speed_m_s / top) for r in self.robots))
