"""The built-in scenarios, by name: the paper's sudden start and the experiments of its figures.

World frame, z up, metres, on the table top; headings in degrees about +z from +x. Each factory
returns a fresh :class:`~evservo.loop.scenario.Scenario`; :data:`BUILTIN` maps names to them.
"""

from __future__ import annotations

from dataclasses import replace

from ..control.stages import StageConfig
from ..pipeline.config import ClassifyConfig
from ..world.paths import Accelerate, Cruise, RobotPath, Stop, Turn, Wait
from .scenario import DVS_HOME_VIEW_XY_M, Scenario
from .settings import DEFAULT_PIPELINE, LoopSettings


def _at_view(dx_m: float = 0.0, dy_m: float = 0.0) -> tuple[float, float]:
    return DVS_HOME_VIEW_XY_M[0] + dx_m, DVS_HOME_VIEW_XY_M[1] + dy_m


def sudden_start(speed_m_s: float = 0.3, accel_m_s2: float = 5.0) -> Scenario:
    """The paper's case: the robot rests at the image centre, then starts suddenly to the image's
    right, cruises 0.45 m and stops."""
    x, y = 0.60, 0.30
    path = RobotPath(
        x, y, -90.0, (Wait(0.5), Accelerate(speed_m_s, accel_m_s2), Cruise(distance_m=0.45), Stop(accel_m_s2))
    )
    return Scenario(
        "sudden-start",
        (path,),
        duration_s=3.0,
        camera_start_xy_m=(x, y),
        description=sudden_start.__doc__.split("\n")[0],
    )


def sudden_start_textured(speed_m_s: float = 0.3, accel_m_s2: float = 5.0) -> Scenario:
    """The sudden start with the textured robot top: its band transitions need 5 mm of travel
    (the width of its two lines) instead of the two-tone top's 0.09 m. Its event gain is the AVF's own on
    this top (:mod:`evservo.loop.gains`: 8 /s, the map's pick)."""
    sc = sudden_start(speed_m_s, accel_m_s2)
    return replace(
        sc,
        name="sudden-start-textured",
        robot_top="textured",
        description=sudden_start_textured.__doc__.split(":")[0].strip(),
        settings=sc.settings.with_source(sc.settings.source, "textured"),
    )


def line() -> Scenario:
    """A gentle straight line at 0.12 m/s, diagonal in the image."""
    x, y = 0.45, 0.20
    path = RobotPath(x, y, -60.0, (Wait(0.3), Accelerate(0.12, 0.5), Cruise(distance_m=0.40), Stop(0.5)))
    return Scenario("line", (path,), duration_s=4.5, camera_start_xy_m=(x, y), description=line.__doc__)


def circle() -> Scenario:
    """One full circle of radius 0.15 m at 0.12 m/s: the camera must turn with the robot (ωz)."""
    x, y = 0.40, 0.0
    path = RobotPath(x, y, -90.0, (Wait(0.3), Accelerate(0.12, 1.0), Turn(360.0, radius_m=0.15), Stop(1.0)))
    return Scenario(
        "circle", (path,), duration_s=9.0, camera_start_xy_m=(x, y), description=circle.__doc__.split(":")[0]
    )


def stop_and_go() -> Scenario:
    """Start, stop, wait, start again: each start is a sudden one."""
    x, y = 0.60, 0.25
    leg = (Accelerate(0.2, 3.0), Cruise(distance_m=0.15), Stop(3.0))
    path = RobotPath(x, y, -90.0, (Wait(0.5),) + leg + (Wait(1.0),) + leg)
    return Scenario(
        "stop-and-go", (path,), duration_s=4.5, camera_start_xy_m=(x, y), description=stop_and_go.__doc__.split(":")[0]
    )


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
        settings=LoopSettings(forced_stage=1, pipeline=pipeline, stages=StageConfig(band_fixed_by_user=True)),
    )


def arm_still() -> Scenario:
    """Figure 10: the arm is held still while the robot crosses the whole image."""
    path = RobotPath(*_at_view(0.0, 0.38), -90.0, (Accelerate(0.2, 2.0), Cruise(distance_m=0.7)))
    return Scenario(
        "arm-still", (path,), duration_s=4.0, description=arm_still.__doc__, settings=LoopSettings(forced_stage=1)
    )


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
