"""The figures a scenario's world allows (evservo.loop.world_bounds): the gain bound of a sampled servo
against the discrete loop itself, the speed bound against the DVS sampler's own rule and the URDF, and
every way a figure enters (fields, TOML, overrides, settings applied to a running loop) refused."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from evservo.loop import BUILTIN, ClosedLoop, load_scenario
from evservo.loop.world_bounds import (
    ROBOT_TOP_HEIGHT_M,
    max_gain_per_s,
    max_image_speed_px_s,
    max_robot_speed_m_s,
)
from evservo.sensor.sampling import DVSSamplingConfig, samples_per_packet
from evservo.world import assets
from evservo.world.cameras import DVS128_SPEC
from evservo.world.sim import World, WorldConfig


def _error_after(gain_per_s: float, rate_hz: float, updates: int = 400) -> float:
    """|e| after ``updates`` updates of a proportional servo on features held between updates: the
    error decays at ė = −λ e(t_k) between the sampling instants t_k (exactly, by integration)."""
    e, period_s = 1.0, 1.0 / rate_hz
    for _ in range(updates):
        e -= gain_per_s * period_s * e
    return abs(e)


@pytest.mark.parametrize("rate_hz", [30.0, 60.0, 1000.0])
def test_the_gain_bound_is_where_the_sampled_loop_stops_converging(rate_hz):
    bound = max_gain_per_s(rate_hz)
    assert _error_after(0.99 * bound, rate_hz) < 1e-1  # converges, slowly, just below
    assert _error_after(1.01 * bound, rate_hz) > 1.0  # grows just above
    assert _error_after(bound, rate_hz) == pytest.approx(1.0)  # at the bound it oscillates forever


@pytest.mark.parametrize("top", assets.ROBOT_TOPS)
def test_the_robot_top_height_is_the_urdfs(top):
    with World(WorldConfig(robot_top=top)) as world:
        assert world.robot_top_height_m(0) == pytest.approx(ROBOT_TOP_HEIGHT_M, abs=1e-9)


@pytest.mark.parametrize("cfg", [DVSSamplingConfig(), DVSSamplingConfig(max_motion_px=0.25, min_period_s=5e-5)])
def test_the_speed_bound_is_where_the_dvs_sampler_runs_out_of_samples(cfg):
    """Below the bound every sample moves the image at most max_motion_px; above it the sampler hits its
    finest sample and the image moves further between two renders (ESIM's rule broken)."""
    packet_s = 1e-3
    px_per_m = DVS128_SPEC.focal_px / (assets.HOME_CAMERA_HEIGHT_M - ROBOT_TOP_HEIGHT_M)
    bound = max_robot_speed_m_s(cfg)
    assert bound * px_per_m == pytest.approx(max_image_speed_px_s(cfg))
    for factor in (0.5, 0.99):
        motion_px = factor * bound * px_per_m * packet_s
        assert motion_px / samples_per_packet(motion_px, packet_s, cfg) <= cfg.max_motion_px + 1e-12
    motion_px = 1.05 * bound * px_per_m * packet_s
    assert motion_px / samples_per_packet(motion_px, packet_s, cfg) > cfg.max_motion_px


def test_the_shipped_scenarios_are_within_the_world():
    for name, make in BUILTIN.items():
        assert make().name == name  # each built-in scenario passes its own check when it is made


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"lambda_per_s": 2000.5}, "lambda_per_s = 2000.5 /s is above 2000 /s"),
        ({"lambda_classical_per_s": 90.0}, "lambda_classical_per_s = 90 /s is above 60 /s"),
        ({"lambda_classical_per_s": 40.0, "frame_rate_hz": 15.0}, "above 30 /s, the most a servo updated at 15 Hz"),
        ({"lambda_per_s": 500.0, "dvs_rate_hz": 100.0}, "above 200 /s, the most a servo updated at 100 Hz"),
        ({"speed_m_s": 30.0}, "above 24 m/s, the fastest the simulated DVS samples faithfully"),
        ({"speed_m_s": 1e9}, "give a speed up to 24 m/s"),
    ],
)
def test_a_figure_beyond_the_world_is_refused_with_its_range(overrides, message):
    with pytest.raises(ValueError, match=message):
        BUILTIN["sudden-start"]().with_overrides(**overrides)


def test_the_bounds_themselves_are_allowed():
    sc = BUILTIN["sudden-start"]().with_overrides(lambda_per_s=2000.0, lambda_classical_per_s=60.0, speed_m_s=24.0)
    assert (sc.settings.lambda_per_s, sc.settings.lambda_classical_per_s) == (2000.0, 60.0)
    assert sc.target.max_speed_m_s == pytest.approx(24.0)


def test_a_toml_and_a_speed_scale_are_checked_too(tmp_path):
    path = tmp_path / "fast.toml"
    path.write_text('[scenario]\nextends = "sudden-start"\nlambda_classical_per_s = 90\n')
    with pytest.raises(ValueError, match="lambda_classical_per_s = 90 /s is above 60 /s"):
        load_scenario(path)
    sc = BUILTIN["sudden-start"]()
    with pytest.raises(ValueError, match="robot_speed_scale"):
        sc.with_settings(robot_speed_scale=1e6)


def test_settings_applied_to_a_running_loop_are_checked_before_they_are_taken():
    sc = BUILTIN["sudden-start"]().with_overrides(duration_s=0.01)
    loop = ClosedLoop(sc)
    try:
        before = loop.settings
        with pytest.raises(ValueError, match="above 60 /s"):
            loop.apply(replace(before, lambda_classical_per_s=61.0))
        loop.step()
        assert loop.settings == before  # nothing half-applied
        assert np.isfinite(loop.snapshot.sim_time_s)
    finally:
        loop.close()
