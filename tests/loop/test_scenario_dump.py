"""The scenario writer (evservo/loop/scenario_dump.py) against the loader: what it writes reads back equal.

The reading side is the project's loader, whose parser is the standard ``tomllib``; the text is also read
by ``tomllib`` alone to check that it is plain TOML with the units of the command line (µs for τ).
"""

from __future__ import annotations

import math
from dataclasses import replace

import pytest
import tomllib
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from evservo.loop import BUILTIN, builtin
from evservo.loop.overrides import override_scenario
from evservo.loop.scenario_dump import scenario_to_toml
from evservo.loop.scenario_toml import load_toml, scenario_from_text
from evservo.pipeline.tracker_config import TrackerConfig
from evservo.world.paths import Accelerate, Cruise, RobotPath, Stop, Turn, Wait

PROPS = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@pytest.mark.parametrize("name", sorted(BUILTIN))
def test_every_builtin_reads_back_equal(name, tmp_path):
    sc = builtin(name)
    text = scenario_to_toml(sc)
    assert scenario_from_text(text, "x.toml") == sc
    path = tmp_path / f"{name}.toml"
    path.write_text(text, encoding="utf-8")
    assert load_toml(path) == sc  # the file path too: what `evservo run FILE.toml` reads
    assert "extends" not in tomllib.loads(text)["scenario"]  # stands alone


def test_units_are_the_command_lines():
    """τ in µs (integers), as `evservo replay --tau1 US` takes them; a gain in 1/s as given."""
    sc = builtin("sudden-start").with_settings(lambda_per_s=7.5)
    sc = override_scenario(sc, {"pipeline.classify.tau1_us": 12_345, "pipeline.classify.tau2_us": 678_901})
    data = tomllib.loads(scenario_to_toml(sc))["scenario"]
    assert data["pipeline"]["classify"] == {"tau1_us": 12_345, "tau2_us": 678_901}
    assert data["lambda_per_s"] == 7.5
    assert isinstance(data["pipeline"]["cluster"]["eps_us"], int)


def test_a_whole_float_in_an_integer_field_is_written_as_an_integer():
    """A slider may hand 20000.0 to an integer field; the loader asks integer fields for integers."""
    sc = override_scenario(builtin("line"), {"pipeline.cluster.eps_us": 20000.0})
    back = scenario_from_text(scenario_to_toml(sc), "x.toml")
    assert back.settings.pipeline.cluster.eps_us == 20000 and isinstance(back.settings.pipeline.cluster.eps_us, int)


def test_what_a_file_cannot_hold_is_refused_by_name():
    sc = builtin("line")
    bad = replace(sc, settings=replace(sc.settings, pipeline=replace(sc.settings.pipeline, sensor_size=(64, 64))))
    with pytest.raises(ValueError, match="sensor_size"):
        scenario_to_toml(bad)


# ------------------------------------------------------------------ changed settings, generated
def _finite(lo, hi):
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


tracker_fields = st.fixed_dictionaries(
    {},
    optional={
        "initial_radius_px": _finite(4.0, 40.0),
        "position_tau_us": st.integers(1000, 500_000),
        "support_threshold": _finite(1.0, 200.0),
        "max_clusters": st.integers(1, 32),
        "switch_ratio": _finite(1.0, 10.0),
        "tracked_min_age_taus": _finite(0.0, 100.0),
    },
)
changes = st.fixed_dictionaries(
    {},
    optional={
        "seed": st.integers(0, 2**40),
        "duration_s": _finite(0.01, 20.0),
        "lambda_per_s": _finite(0.5, 150.0),
        "lambda_classical_per_s": _finite(0.5, 60.0),
        "mode": st.sampled_from(["auto", "events", "classical"]),
        "source": st.sampled_from(["avf", "tracker"]),
        "forced_stage": st.sampled_from([None, 1, 2, 3]),
        "robot_speed_scale": _finite(0.1, 3.0),
        "feedforward": st.booleans(),
        "render_rgb": st.booleans(),
        "rotation_rule": st.sampled_from(["gated", "always", "never"]),
        "axis_confidence_min": _finite(0.0, 1.0),
        "estimator": st.sampled_from(["none", "kalman"]),
        "estimator_events.sigma_px": _finite(0.1, 20.0),
        "estimator_frames.max_bridge_s": _finite(0.0, 0.5),
        "arm.limit_scaling": st.sampled_from(["separate", "together"]),
        "feedforward_smoothing_s": _finite(0.0, 1.0),
        "pipeline.filter.kind": st.sampled_from(["background_activity", "median", "none"]),
        "pipeline.filter.correlation_time_us": st.integers(1, 50_000),
        "pipeline.cluster.eps_us": st.integers(1000, 500_000),
        "pipeline.cluster.r_px": _finite(1.0, 64.0),
        "pipeline.feature.window_us": st.integers(5000, 500_000),
        "pipeline.classify.tau1_us": st.integers(100, 100_000),
        "pipeline.classify.tau2_us": st.integers(200_000, 3_980_000),
        "stages.band_fixed_by_user": st.booleans(),
        "stages.lost_hold_s": _finite(0.0, 2.0),
        "arm.posture_q_rad": st.tuples(*[_finite(-1.0, 1.0)] * 7),
        "arm.desired_height_m": _finite(0.3, 0.7),
        "classical.table_level": _finite(0.1, 0.9),
        "sensor.noise_rate_hz": _finite(0.0, 5.0),
        "sensor.refractory_us": st.integers(0, 5000),
        "frame_camera.delay_s": _finite(0.0, 0.1),
        "dvs_rate_hz": st.sampled_from([500.0, 1000.0, 2000.0]),
        "camera_start_xy_m": st.tuples(_finite(0.3, 0.7), _finite(-0.45, 0.45)),
        "arm_drive.accel_limits_rad_s2": st.tuples(*[_finite(0.5, 50.0)] * 7),
        "description": st.text(max_size=40),
    },
)


@PROPS
@given(st.sampled_from(sorted(BUILTIN)), changes, st.one_of(st.none(), tracker_fields))
def test_changed_settings_read_back_equal(name, values, tracker):
    try:
        sc = override_scenario(builtin(name), values)
        if tracker is not None:
            sc = override_scenario(sc, {"pipeline.tracker": TrackerConfig(**tracker)})
    except ValueError:
        assume(False)  # a combination the core refuses (τ1 ≥ τ2, a view off the world, …): not a scenario
    text = scenario_to_toml(sc)
    assert scenario_from_text(text, "gen.toml") == sc


paths = st.lists(
    st.one_of(
        st.builds(Wait, _finite(0.0, 2.0)),
        st.builds(Accelerate, _finite(0.0, 0.5), _finite(0.1, 5.0)),
        st.builds(Cruise, distance_m=_finite(0.0, 0.3)),
        st.builds(Cruise, duration_s=_finite(0.0, 1.0)),
        st.builds(Turn, st.one_of(_finite(-180.0, -1.0), _finite(1.0, 180.0)), _finite(0.0, 0.3)),
        st.builds(Stop, _finite(0.5, 5.0)),
    ),
    max_size=6,
)


@PROPS
@given(paths, _finite(0.3, 0.9), _finite(-0.3, 0.3), _finite(-180.0, 180.0))
def test_robot_paths_read_back_equal(segments, x, y, yaw):
    try:
        sc = replace(builtin("sudden-start"), robots=(RobotPath(x, y, yaw, tuple(segments)),))
    except ValueError:
        assume(False)  # a wait while moving, a path off the table: the core refuses it
    back = scenario_from_text(scenario_to_toml(sc), "gen.toml")
    assert back == sc
    assert all(math.isclose(a.start_x_m, b.start_x_m, rel_tol=0) for a, b in zip(back.robots, sc.robots))
