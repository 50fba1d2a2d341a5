"""Scenarios: the built-ins, TOML loading, and errors that name the key."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from evservo.loop import BUILTIN, DVS_HOME_VIEW_XY_M, Scenario, builtin, load_scenario
from evservo.loop.scenario_toml import load_toml, scenario_from_dict
from evservo.world.paths import Accelerate, Cruise, Stop, Wait

DOCS = Path(__file__).resolve().parents[2] / "docs" / "scenarios.md"


def test_every_builtin_builds_and_its_target_moves():
    for name in ("sudden-start", "line", "circle", "stop-and-go", "two-robots", "arm-still"):
        sc = builtin(name)
        assert sc.name == name
        assert sc.target.motion_onset_s is not None
        assert sc.target.motion_onset_s < sc.duration_s
        assert sc.settings.mode == "auto"  # the tracking ones run the paper's three stages; the others force stage 1


def test_two_robots_speeds_are_three_times_apart_and_the_band_splits_them():
    sc = builtin("two-robots")
    fast, slow = (r.max_speed_m_s for r in sc.robots)
    assert fast == pytest.approx(3 * slow)
    half_top_m = 0.09
    tau1 = sc.settings.pipeline.classify.tau1_us
    assert half_top_m / fast * 1e6 < tau1 < half_top_m / slow * 1e6 < sc.settings.pipeline.classify.tau2_us


def test_tracking_scenarios_begin_with_the_robot_at_the_image_centre():
    for name in ("sudden-start", "line", "circle", "stop-and-go"):
        sc = builtin(name)
        s = sc.target.state_at(0.0)
        assert (s.x_m, s.y_m) == pytest.approx(sc.camera_start_xy_m or DVS_HOME_VIEW_XY_M)


def test_camera_start_must_be_reachable():
    with pytest.raises(ValueError, match=r"scenario\.camera_start_xy_m must be inside x 0\.3\.\.0\.7"):
        scenario_from_dict({"scenario": {"extends": "sudden-start", "camera_start_xy_m": [0.85, 0.3]}})
    with pytest.raises(ValueError, match=r"scenario\.camera_start_xy_m must be an array"):
        scenario_from_dict({"scenario": {"extends": "sudden-start", "camera_start_xy_m": 0.3}})


def test_speed_override_scales_every_robot_alike():
    sc = builtin("two-robots").with_overrides(speed_m_s=0.6, mode="events", seed=3, duration_s=1.0)
    assert [r.max_speed_m_s for r in sc.robots] == pytest.approx([0.6, 0.2])
    assert (sc.settings.mode, sc.seed, sc.duration_s) == ("events", 3, 1.0)


def test_unknown_name_lists_the_builtins():
    with pytest.raises(ValueError, match="built-in scenarios are"):
        load_scenario("nope")


def test_docs_example_loads(tmp_path):
    block = re.search(r"```toml\n(.*?)```", DOCS.read_text(), re.S).group(1)
    f = tmp_path / "example.toml"
    f.write_text(block)
    sc = load_toml(f)
    assert sc.name == "my-start" and sc.settings.forced_stage == 1 and sc.duration_s == 3.0
    segs = sc.robots[0].segments
    assert isinstance(segs[0], Wait) and isinstance(segs[1], Accelerate) and isinstance(segs[2], Cruise)
    assert isinstance(segs[-1], Stop)
    assert sc.settings.pipeline.classify.tau2_us == 1_000_000 and sc.settings.stages.band_factor == 3.0
    assert sc.settings.source == "avf" and sc.settings.pipeline.tracker.support_threshold == 10.0
    assert (sc.dvs_rate_hz, sc.frame_camera.delay_s, sc.arm_drive.command_period_s) == (1000.0, 0.0205, 0.002)
    assert sc.dvs_sampling.max_motion_px == 0.5


def test_toml_without_extends(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text(
        """
[scenario]
name = "mine"
duration_s = 2
mode = "classical"
[[scenario.robots]]
start_x_m = 0.6
start_y_m = 0
segments = [{ kind = "accelerate", speed_m_s = 0.2, accel_m_s2 = 1 }]
[scenario.sensor]
noise_rate_hz = 0.5
"""
    )
    sc = load_scenario(str(f))
    assert isinstance(sc, Scenario) and sc.settings.mode == "classical" and sc.duration_s == 2.0
    assert sc.sensor.noise_rate_hz == 0.5 and sc.robots[0].max_speed_m_s == pytest.approx(0.2)


def _robot(*segments):
    return {"start_x_m": 0.6, "start_y_m": 0.0, "segments": list(segments)}


BAD = [
    (
        {
            "robots": [
                _robot(
                    {"kind": "wait", "duration_s": 1},
                    {"kind": "accelerate", "speed_m_s": 0.1, "accel_m_s2": 1},
                    {"kind": "accelerate", "speed_m_s": -0.1, "accel_m_s2": 1},
                )
            ]
        },
        r"scenario\.robots\[0\]\.segments\[2\]\.speed_m_s must be >= 0",
    ),
    ({"robots": [_robot({"kind": "jump"})]}, r"scenario\.robots\[0\]\.segments\[0\]\.kind must be one of"),
    (
        {"robots": [_robot({"kind": "wait", "duration_s": 1, "speed": 2})]},
        r"scenario\.robots\[0\]\.segments\[0\]\.speed is not a known key",
    ),
    (
        {"robots": [_robot({"kind": "accelerate", "speed_m_s": 0.1})]},
        r"scenario\.robots\[0\]\.segments\[0\]\.accel_m_s2 is missing",
    ),
    (
        {"robots": [_robot({"kind": "wait", "duration_s": "long"})]},
        r"scenario\.robots\[0\]\.segments\[0\]\.duration_s must be a number",
    ),
    ({"robots": [{"start_y_m": 0.0}]}, r"scenario\.robots\[0\]\.start_x_m is missing"),
    ({"durationn_s": 3}, r"scenario\.durationn_s is not a known key"),
    ({"duration_s": -1}, r"scenario\.duration_s must be > 0"),
    ({"mode": "frames"}, r"scenario\.mode must be one of"),
    ({"seed": 1.5}, r"scenario\.seed must be an integer"),
    ({"feedforward": 1}, r"scenario\.feedforward must be true or false"),
    ({"forced_stage": 4}, r"scenario\.forced_stage must be 1, 2, 3"),
    ({"target_robot": 2}, r"scenario\.target_robot must be an index in 0\.\.0"),
    ({"sensor": {"threshold_on": -1}}, r"scenario\.sensor\.threshold_on must be"),
    ({"sensor": {"colour": 1}}, r"scenario\.sensor\.colour is not a known key"),
    (
        {"pipeline": {"classify": {"tau1_us": 5, "tau2_us": 2}}},
        r"scenario\.pipeline\.classify: ClassifyConfig needs tau1_us < tau2_us",
    ),
    ({"pipeline": {"cluster": {"r_px": 0.0}}}, r"scenario\.pipeline\.cluster\.r_px \(r\) must be > 0"),
    ({"pipeline": {"sensor_size": 3}}, r"scenario\.pipeline\.sensor_size is not a known key"),
    ({"stages": {"mode": "events"}}, r"scenario\.stages\.mode is not a key: set scenario\.mode"),
    ({"stages": {"band_factor": 0.5}}, r"scenario\.stages\.band_factor must be > 1"),
    ({"extends": "sideways"}, r"scenario\.extends must name a built-in"),
]


@pytest.mark.parametrize("changes, message", BAD)
def test_bad_values_name_the_key(changes, message):
    with pytest.raises(ValueError, match=message):
        scenario_from_dict({"scenario": {"extends": "sudden-start", **changes}})


def test_missing_required_keys_without_extends():
    with pytest.raises(ValueError, match=r"scenario\.duration_s is missing"):
        scenario_from_dict({"scenario": {"name": "x", "robots": [_robot()]}})
    with pytest.raises(ValueError, match="needs a \\[scenario\\] table"):
        scenario_from_dict({})
    with pytest.raises(ValueError, match=r"the file\.robots is not a known key"):
        scenario_from_dict({"robots": []})


def test_file_errors_name_the_file(tmp_path):
    f = tmp_path / "broken.toml"
    f.write_text("[scenario\n")
    with pytest.raises(ValueError, match="broken.toml: not valid TOML"):
        load_toml(f)
    with pytest.raises(ValueError, match="does not exist"):
        load_toml(tmp_path / "absent.toml")


def test_builtin_table_is_complete():
    assert set(BUILTIN) == {
        "sudden-start",
        "sudden-start-textured",
        "line",
        "circle",
        "stop-and-go",
        "two-robots",
        "arm-still",
    }
