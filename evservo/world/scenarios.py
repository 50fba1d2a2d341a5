"""Scenarios: who moves where, with which sensor, pipeline, stage and servo parameters.

A :class:`Scenario` is plain frozen data; :mod:`evservo.loop` runs it. The built-ins
(:data:`BUILTIN`, by name) cover the paper's experiments; :func:`load_scenario` also reads
TOML files (schema in ``docs/scenarios.md``; loading in :mod:`evservo.world.scenario_toml`).

Positions are in the world frame (z up, metres) on the table top. In the arm's home pose the
DVS looks straight down at :data:`DVS_HOME_VIEW_XY_M`; its image x (right) is world −y and its
image y (down) is world −x, so a robot heading ``-90°`` (world −y) crosses the image to the right.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

from ..control.stages import MODES, StageConfig
from ..pipeline.config import ClassifyConfig, FilterConfig, PipelineConfig
from ..sensor import SensorConfig
from .assets import ROBOT_TOPS
from .paths import Accelerate, Cruise, RobotPath, Stop, Turn, Wait
from .raster import RENDERERS

DVS_HOME_VIEW_XY_M = (0.65, -0.03)
"""Where the DVS's optical axis meets the table in the home pose (the cameras sit 6 cm apart
across the flange, centred over (0.65, 0)); a test checks it against the world."""


VIEW_LIMITS_XY_M = (0.30, 0.70, -0.45, 0.45)
"""Where the DVS's view centre may start (x_min, x_max, y_min, y_max in m): the region the arm
reaches at the home height with the camera looking straight down."""


DEFAULT_PIPELINE = PipelineConfig(filter=FilterConfig(correlation_time_us=20_000))
"""The pipeline of the scenarios: the background-activity filter's correlation time is 20 ms,
2.5 DVS sample periods at 125 Hz. The simulated sensor's events come per render, so an edge that
moves less than a pixel per sample (slow or diagonal motion) lights isolated pixels whose
neighbours fired one or more samples earlier: with the pipeline's 2 ms default they are all
dropped as noise. At 0.2 Hz per pixel, 20 ms still drops ~97 % of the shot noise."""


def _check(ok: bool, name: str, rule: str, value) -> None:
    if not ok:
        raise ValueError(f"Scenario.{name} must be {rule}, got {value!r}")


@dataclass(frozen=True)
class Scenario:
    """One experiment.

    - ``robots``: the mobile robots' paths (1..8); ``target_robot`` is the one the arm tracks and
      the one whose true centre the error and the loss are judged on.
    - ``duration_s``: simulated time of a headless run. ``seed``: seeds the sensor's noise and
      mismatch (the only randomness).
    - ``mode``: ``auto`` (the paper's three stages), ``events`` (AVF only), ``classical`` (frame
      camera only). ``forced_stage``: pin a stage (1 = the arm held still) or None.
    - ``lambda_per_s``: IBVS gain λ (1/s) on the AVF (stage 2); ``lambda_classical_per_s``: on the
      frame camera (stage 3); each source has its own rate and latency, hence its own stable gain.
      The defaults: 20 is the highest stable classical gain of the sudden-start sweep
      (``scripts/sweep_lambda.py``); 60 on the AVF was its pick before the robot's top was placed
      at its URDF height, and the AVF servo on the two-tone top hardly depends on λ (README).
    - ``dvs_rate_hz``: DVS sampling rate = control rate of stages 1–2 (one packet per sample).
    - ``feedforward``: add the target's image velocity measured from the AVF (stage 2).
    - ``camera_start_xy_m``: where the DVS looks straight down at the start (world x, y, m; the arm
      is placed there at the home height and orientation), or None for the home pose's
      :data:`DVS_HOME_VIEW_XY_M`.
    - ``sensor``, ``pipeline``, ``stages``: the parameters of those parts (``stages.mode`` follows ``mode``).
    - ``robot_top``: the mobile robots' top, one of :data:`~evservo.world.assets.ROBOT_TOPS`:
      ``"two_tone"`` (default; front half white, back half black) or ``"textured"`` (two 5 mm
      lines, at the front edge and the mid-line, on filler regions; it has its own default s_d).
    - ``renderer``: how the hand cameras are rendered, one of :data:`~evservo.world.raster.RENDERERS`:
      ``"fast"`` (default; area coverage, :mod:`evservo.world.raster`) or ``"pybullet"`` (TinyRenderer).
    """

    name: str
    robots: tuple[RobotPath, ...]
    duration_s: float
    description: str = ""
    mode: str = "auto"
    seed: int = 0
    forced_stage: int | None = None
    target_robot: int = 0
    lambda_per_s: float = 60.0
    lambda_classical_per_s: float = 20.0
    dvs_rate_hz: float = 125.0
    feedforward: bool = False
    camera_start_xy_m: tuple[float, float] | None = None
    sensor: SensorConfig = field(default_factory=SensorConfig)
    pipeline: PipelineConfig = DEFAULT_PIPELINE
    stages: StageConfig = field(default_factory=StageConfig)
    robot_top: str = "two_tone"
    renderer: str = "fast"

    def __post_init__(self) -> None:
        _check(isinstance(self.name, str) and bool(self.name), "name", "a non-empty string", self.name)
        object.__setattr__(self, "robots", tuple(self.robots))
        _check(1 <= len(self.robots) <= 8, "robots", "1..8 robot paths", len(self.robots))
        for i, r in enumerate(self.robots):
            _check(isinstance(r, RobotPath), f"robots[{i}]", "a RobotPath", r)
        _check(_num(self.duration_s) and self.duration_s > 0, "duration_s", "> 0 (s)", self.duration_s)
        _check(self.mode in MODES, "mode", f"one of {MODES}", self.mode)
        _check(isinstance(self.seed, int) and not isinstance(self.seed, bool) and self.seed >= 0, "seed", "an integer >= 0", self.seed)
        _check(self.forced_stage in (None, 1, 2, 3), "forced_stage", "1, 2, 3 or absent", self.forced_stage)
        _check(
            isinstance(self.target_robot, int) and 0 <= self.target_robot < len(self.robots),
            "target_robot",
            f"an index in 0..{len(self.robots) - 1}",
            self.target_robot,
        )
        for name in ("lambda_per_s", "lambda_classical_per_s"):
            _check(_num(getattr(self, name)) and getattr(self, name) > 0, name, "> 0 (1/s)", getattr(self, name))
        _check(_num(self.dvs_rate_hz) and 10 <= self.dvs_rate_hz <= 10_000, "dvs_rate_hz", "in [10, 10000] Hz", self.dvs_rate_hz)
        _check(isinstance(self.feedforward, bool), "feedforward", "true or false", self.feedforward)
        if self.camera_start_xy_m is not None:
            xy = tuple(self.camera_start_xy_m)
            _check(len(xy) == 2 and all(_num(v) for v in xy), "camera_start_xy_m", "two numbers (x_m, y_m)", xy)
            lo_x, hi_x, lo_y, hi_y = VIEW_LIMITS_XY_M
            _check(lo_x <= xy[0] <= hi_x and lo_y <= xy[1] <= hi_y, "camera_start_xy_m",
                   f"inside x {lo_x}..{hi_x}, y {lo_y}..{hi_y} m (where the arm reaches at the home height)", xy)
            object.__setattr__(self, "camera_start_xy_m", (float(xy[0]), float(xy[1])))
        _check(self.robot_top in ROBOT_TOPS, "robot_top", f"one of {ROBOT_TOPS}", self.robot_top)
        _check(self.renderer in RENDERERS, "renderer", f"one of {RENDERERS}", self.renderer)
        for name, cls in (("sensor", SensorConfig), ("pipeline", PipelineConfig), ("stages", StageConfig)):
            _check(isinstance(getattr(self, name), cls), name, f"a {cls.__name__}", getattr(self, name))
        if self.stages.mode != self.mode:
            object.__setattr__(self, "stages", replace(self.stages, mode=self.mode))

    @property
    def target(self) -> RobotPath:
        return self.robots[self.target_robot]

    def with_overrides(
        self,
        *,
        mode: str | None = None,
        speed_m_s: float | None = None,
        seed: int | None = None,
        duration_s: float | None = None,
        lambda_per_s: float | None = None,
        lambda_classical_per_s: float | None = None,
    ) -> "Scenario":
        """A copy with the command line's overrides. ``speed_m_s`` sets the target robot's top speed;
        every robot's speeds scale by the same factor (their ratio is kept)."""
        changes: dict = {}
        if mode is not None:
            changes["mode"] = mode
        if seed is not None:
            changes["seed"] = seed
        if duration_s is not None:
            changes["duration_s"] = duration_s
        if lambda_per_s is not None:
            changes["lambda_per_s"] = lambda_per_s
        if lambda_classical_per_s is not None:
            changes["lambda_classical_per_s"] = lambda_classical_per_s
        if speed_m_s is not None:
            top = self.target.max_speed_m_s
            if not (_num(speed_m_s) and speed_m_s > 0):
                raise ValueError(f"speed_m_s must be > 0 (m/s), got {speed_m_s!r}")
            if top <= 0:
                raise ValueError(f"scenario {self.name!r}: the target robot never moves, so its speed cannot be set")
            changes["robots"] = tuple(r.with_speed_scale(speed_m_s / top) for r in self.robots)
        return replace(self, **changes)


def _num(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


# ------------------------------------------------------------------------- built-ins
def _at_view(dx_m: float = 0.0, dy_m: float = 0.0) -> tuple[float, float]:
    return DVS_HOME_VIEW_XY_M[0] + dx_m, DVS_HOME_VIEW_XY_M[1] + dy_m


def sudden_start(speed_m_s: float = 0.3, accel_m_s2: float = 5.0) -> Scenario:
    """The paper's case: the robot rests at the image centre, then starts suddenly to the image's
    right, cruises 0.45 m and stops."""
    x, y = 0.60, 0.30
    path = RobotPath(x, y, -90.0, (Wait(0.5), Accelerate(speed_m_s, accel_m_s2), Cruise(distance_m=0.45), Stop(accel_m_s2)))
    return Scenario("sudden-start", (path,), duration_s=3.0, camera_start_xy_m=(x, y),
                    description=sudden_start.__doc__.split("\n")[0])


def sudden_start_textured(speed_m_s: float = 0.3, accel_m_s2: float = 5.0) -> Scenario:
    """The sudden start with the textured robot top: its band transitions need 5 mm of travel
    (the width of its two lines) instead of the two-tone top's 0.09 m."""
    sc = sudden_start(speed_m_s, accel_m_s2)
    return replace(sc, name="sudden-start-textured", robot_top="textured",
                   description=sudden_start_textured.__doc__.split(":")[0].strip())


def line() -> Scenario:
    """A gentle straight line at 0.12 m/s, diagonal in the image."""
    x, y = 0.45, 0.20
    path = RobotPath(x, y, -60.0, (Wait(0.3), Accelerate(0.12, 0.5), Cruise(distance_m=0.40), Stop(0.5)))
    return Scenario("line", (path,), duration_s=4.5, camera_start_xy_m=(x, y), description=line.__doc__)


def circle() -> Scenario:
    """One full circle of radius 0.15 m at 0.12 m/s: the camera must turn with the robot (ωz)."""
    x, y = 0.40, 0.0
    path = RobotPath(x, y, -90.0, (Wait(0.3), Accelerate(0.12, 1.0), Turn(360.0, radius_m=0.15), Stop(1.0)))
    return Scenario("circle", (path,), duration_s=9.0, camera_start_xy_m=(x, y),
                    description=circle.__doc__.split(":")[0])


def stop_and_go() -> Scenario:
    """Start, stop, wait, start again: each start is a sudden one."""
    x, y = 0.60, 0.25
    leg = (Accelerate(0.2, 3.0), Cruise(distance_m=0.15), Stop(3.0))
    path = RobotPath(x, y, -90.0, (Wait(0.5),) + leg + (Wait(1.0),) + leg)
    return Scenario("stop-and-go", (path,), duration_s=4.5, camera_start_xy_m=(x, y),
                    description=stop_and_go.__doc__.split(":")[0])


def two_robots() -> Scenario:
    """Figures 4–5: two robots, one 3× faster than the other, cross the view of the still arm.

    Δt of a robot's uniform half-top (0.09 m) is 0.09 m / v: 0.3 s for the fast robot (0.3 m/s),
    0.9 s for the slow one (0.1 m/s). The band is fixed between them (τ1 = 0.52 s, the geometric
    mean): the fast robot's transitions fall in class 0 (fast), the slow one's in class 1 (band).
    """
    fast = RobotPath(*_at_view(0.10, 0.30), -90.0, (Wait(0.2), Accelerate(0.3, 3.0)))
    slow = RobotPath(*_at_view(-0.10, 0.10), -90.0, (Wait(0.2), Accelerate(0.1, 3.0)))
    pipeline = replace(DEFAULT_PIPELINE, classify=ClassifyConfig(tau1_us=520_000, tau2_us=3_000_000))
    return Scenario(
        "two-robots",
        (fast, slow),
        duration_s=2.2,
        description="Figures 4–5: two robots at speeds 3× apart cross the view of the still arm",
        forced_stage=1,
        pipeline=pipeline,
        stages=StageConfig(band_fixed_by_user=True),
    )


def arm_still() -> Scenario:
    """Figure 10: the arm is held still while the robot crosses the whole image."""
    path = RobotPath(*_at_view(0.0, 0.38), -90.0, (Accelerate(0.2, 2.0), Cruise(distance_m=0.7)))
    return Scenario("arm-still", (path,), duration_s=4.0, description=arm_still.__doc__, forced_stage=1)


BUILTIN = {
    "sudden-start": sudden_start,
    "sudden-start-textured": sudden_start_textured,
    "line": line,
    "circle": circle,
    "stop-and-go": stop_and_go,
    "two-robots": two_robots,
    "arm-still": arm_still,
}
"""Built-in scenario factories by name."""


def builtin(name: str) -> Scenario:
    """The built-in scenario ``name`` (one of :data:`BUILTIN`)."""
    if name not in BUILTIN:
        raise ValueError(f"unknown scenario {name!r}; built-in scenarios are {sorted(BUILTIN)}, or give a .toml file")
    return BUILTIN[name]()


def load_scenario(name_or_path: str) -> Scenario:
    """A built-in by name, or a TOML scenario file (a path ending in ``.toml``)."""
    from pathlib import Path

    if str(name_or_path) in BUILTIN:
        return builtin(str(name_or_path))
    path = Path(name_or_path)
    if path.suffix == ".toml":
        from .scenario_toml import load_toml

        return load_toml(path)
    return builtin(str(name_or_path))
