"""The figures a scenario's world allows: the highest gain each servo's update rate admits and the
fastest robot the simulated DVS still samples faithfully.

Both are checked wherever a gain or a speed enters (a scenario's fields, its TOML, the command line,
a sweep's grid cell, the app's sliders through :meth:`evservo.loop.ClosedLoop.apply`), so a figure
beyond them is refused with its range instead of running a simulation whose result means nothing.

**Gain.** A proportional image servo that updates its command every ``T`` seconds from features
held between updates reduces the error per update by ``λ T`` (``e[k+1] = (1 − λ T) e[k]`` for the
linearised loop, the interaction matrix exact): it converges only while ``|1 − λ T| < 1``, i.e.
``λ < 2 / T``, and at ``λ T = 2`` it oscillates forever (the pole ``1 − λ T`` of a sampled
first-order loop must lie inside the unit circle: a textbook result, no tuning). A gain above
``2 × rate`` diverges whatever the sensor, so it is refused; the latency of each pipeline makes the
stable range narrower still, which is what the gain sweeps measure. The rates: the DVS packet rate
for the event stages (``Scenario.dvs_rate_hz``) and the frame rate for the classical stage
(``Scenario.frame_camera.frame_rate_hz``).

**Speed.** The DVS model samples the scene so that the image moves at most ``max_motion_px`` between
two renders (ESIM's rule, :mod:`evservo.sensor.sampling`) with renders no closer than
``min_period_s``: the image may move at most ``max_motion_px / min_period_s`` px/s (5,000 px/s with
the defaults) before the model skips pixels and its events stop meaning anything. At the home view
(the DVS :data:`~evservo.world.assets.HOME_CAMERA_HEIGHT_M` above the table, the robots' top
:data:`ROBOT_TOP_HEIGHT_M` above it) a robot at ``v`` m/s moves ``v f / Z`` px/s, which bounds the
robots' top speed (about 24 m/s with the defaults; the robot of the paper moves at under 1 m/s).
"""

from __future__ import annotations

from typing import Any

from ..sensor.sampling import DVSSamplingConfig
from ..world.assets import HOME_CAMERA_HEIGHT_M
from ..world.cameras import DVS128_SPEC
from .settings import LoopSettings

DISCRETE_GAIN_BOUND = 2.0
"""λ T at which a sampled proportional loop stops converging (dimensionless; |1 − λ T| < 1)."""
ROBOT_TOP_HEIGHT_M = 0.06
"""Height of the mobile robots' top above the table (m): the plane of their features, from the URDFs
(``World.robot_top_height_m``; assets/urdf/make_urdf.py)."""


def max_gain_per_s(update_rate_hz: float) -> float:
    """The highest gain λ (1/s) a proportional servo updated at ``update_rate_hz`` (Hz) admits."""
    return DISCRETE_GAIN_BOUND * float(update_rate_hz)


def max_image_speed_px_s(sampling: DVSSamplingConfig) -> float:
    """The fastest image motion (px/s) the DVS model samples within ESIM's bound."""
    return sampling.max_motion_px / sampling.min_period_s


def max_robot_speed_m_s(sampling: DVSSamplingConfig) -> float:
    """The fastest robot (m/s on the table) the DVS model samples faithfully at the home view."""
    depth_m = HOME_CAMERA_HEIGHT_M - ROBOT_TOP_HEIGHT_M
    return max_image_speed_px_s(sampling) * depth_m / DVS128_SPEC.focal_px


def check_within_world(scenario: Any, settings: LoopSettings | None = None) -> None:
    """Raise ``ValueError`` naming the figure, its range and why when ``settings`` (default: the
    scenario's own) ask for a gain or a robot speed the :class:`~evservo.loop.scenario.Scenario`
    ``scenario`` does not allow (typed loosely: the scenario checks itself with this while it is made)."""
    s = scenario.settings if settings is None else settings
    gains = (
        ("lambda_per_s", s.lambda_per_s, scenario.dvs_rate_hz, "the DVS packet rate (dvs_rate_hz)"),
        (
            "lambda_classical_per_s",
            s.lambda_classical_per_s,
            scenario.frame_camera.frame_rate_hz,
            "the frame rate (frame_camera.frame_rate_hz)",
        ),
    )
    for name, gain, rate_hz, what in gains:
        bound = max_gain_per_s(rate_hz)
        if gain > bound:
            raise ValueError(
                f"{name} = {gain:g} /s is above {bound:g} /s, the most a servo updated at {rate_hz:g} Hz "
                f"({what}) admits (λ ≤ 2 × rate: above it the loop diverges whatever the sensor); "
                f"give a gain in (0, {bound:g}] /s or raise the rate"
            )
    top = max(r.max_speed_m_s for r in scenario.robots) * s.robot_speed_scale
    bound = max_robot_speed_m_s(scenario.dvs_sampling)
    if top > bound:
        raise ValueError(
            f"the fastest robot would move at {top:g} m/s (its path's top speed × robot_speed_scale "
            f"{s.robot_speed_scale:g}), above {bound:.3g} m/s, the fastest the simulated DVS samples "
            f"faithfully (dvs_sampling: {scenario.dvs_sampling.max_motion_px:g} px per render, renders "
            f"≥ {scenario.dvs_sampling.min_period_s * 1e3:g} ms apart, seen from the home height); "
            f"give a speed up to {bound:.3g} m/s"
        )
