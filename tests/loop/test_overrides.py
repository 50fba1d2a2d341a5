"""The one way a scenario is changed from outside (evservo.loop.overrides): dotted paths, one replace per
object, keys as the command line, the grid, scenario files and the app name them."""

from __future__ import annotations

import pytest

from evservo.loop import builtin
from evservo.loop.overrides import override_scenario, replace_path, replace_paths, scenario_path


def test_keys_of_one_object_change_together_so_a_band_can_move_past_its_old_edge():
    s = builtin("sudden-start").settings
    c = s.pipeline.classify
    moved = replace_paths(s, {"pipeline.classify.tau1_us": c.tau2_us + 10, "pipeline.classify.tau2_us": c.tau2_us + 20})
    assert (moved.pipeline.classify.tau1_us, moved.pipeline.classify.tau2_us) == (c.tau2_us + 10, c.tau2_us + 20)
    with pytest.raises(ValueError):
        replace_path(s, "pipeline.classify.tau1_us", c.tau2_us + 10)  # alone it crosses τ2


def test_a_number_indexes_a_tuple_and_integers_become_floats_for_float_fields():
    sc = builtin("two-robots")
    out = replace_paths(sc, {"robots.1.start_x_m": 0.5, "settings.lambda_per_s": 3})
    assert out.robots[1].start_x_m == 0.5 and out.robots[0] == sc.robots[0]
    assert isinstance(out.settings.lambda_per_s, float) and out.settings.lambda_per_s == 3.0


def test_overlapping_paths_and_failed_checks_name_the_keys_the_user_wrote():
    sc = builtin("sudden-start")
    with pytest.raises(ValueError, match="keys 'sensor' and 'sensor.threshold_on' overlap; keep one"):
        replace_paths(sc, {"sensor": sc.sensor, "sensor.threshold_on": 0.3})
    with pytest.raises(ValueError, match=r"^grid key mode = 'fast': LoopSettings.mode must be one of"):
        override_scenario(sc, {"mode": "fast"}, what="grid key")
    with pytest.raises(ValueError, match="^LoopSettings.mode must be one of"):  # what=None: the object's own error
        override_scenario(sc, {"mode": "fast"})
    with pytest.raises(ValueError, match="key 'modee' is not a field"):
        override_scenario(sc, {"modee": "events"})


def test_scenario_keys_name_a_scenario_field_a_settings_field_or_either_with_its_prefix():
    sc = builtin("sudden-start")
    assert scenario_path(sc, "seed") == ("seed",)
    assert scenario_path(sc, "stages.lost_hold_s") == ("settings", "stages", "lost_hold_s")
    assert scenario_path(sc, "settings.mode") == ("settings", "mode")
    assert scenario_path(sc, "scenario.sensor.threshold_on") == ("sensor", "threshold_on")
    assert scenario_path(sc, "nothing") is None


def test_with_overrides_goes_through_the_same_keys():
    sc = builtin("sudden-start")
    a = sc.with_overrides(mode="events", source="tracker", seed=3, speed_m_s=0.6, frame_rate_hz=200.0)
    b = override_scenario(
        sc,
        {
            "mode": "events",
            "source": "tracker",
            "seed": 3,
            "frame_camera.frame_rate_hz": 200.0,
            "frame_camera.exposure_s": min(sc.frame_camera.exposure_s, 1 / 200.0),
            "speed_m_s": 0.6,
        },
    )
    assert a == b and a.target.max_speed_m_s == pytest.approx(0.6) and a.frame_camera.exposure_s <= 1 / 200.0
    assert sc.with_settings(lambda_per_s=5.0).settings.lambda_per_s == 5.0
