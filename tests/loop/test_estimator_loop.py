"""The estimator in the loop: its settings from TOML, the command line and overrides (bad noise refused
before anything runs, naming the value and its range), and its wiring checked against the loop
without it."""

from __future__ import annotations

import numpy as np
import pytest

from evservo.cli.main import main
from evservo.control.estimator import EstimatorConfig
from evservo.loop import LoopSettings, load_scenario
from evservo.loop.scenario_toml import scenario_from_dict
from evservo.runs.run import FEATURE_STATES, feature_fractions, run_scenario


def test_toml_keys_set_the_estimator_of_both_sensors():
    sc = scenario_from_dict(
        {
            "scenario": {
                "extends": "sudden-start",
                "estimator": "kalman",
                "estimator_events": {"sigma_px": 3, "max_bridge_s": 0.02},
                "estimator_frames": {"accel_psd_m2_s3": 0.2},
            }
        }
    )
    s = sc.settings
    assert s.estimator == "kalman"
    assert s.estimator_events == EstimatorConfig(sigma_px=3.0, max_bridge_s=0.02)
    assert s.estimator_frames == EstimatorConfig(sigma_px=0.15, accel_psd_m2_s3=0.2)


@pytest.mark.parametrize(
    "changes, message",
    [
        ({"estimator": "ekf"}, r"scenario\.estimator must be one of \('none', 'kalman'\), got 'ekf'"),
        ({"estimator_events": {"sigma_px": 0}}, r"scenario\.estimator_events\.sigma_px must be a finite number > 0"),
        ({"estimator_frames": {"sigma_px": -1.5}}, r"scenario\.estimator_frames\.sigma_px must be .*got -1\.5"),
        (
            {"estimator_events": {"accel_psd_m2_s3": -0.1}},
            r"scenario\.estimator_events\.accel_psd_m2_s3 must be a finite number > 0 \(m²/s³.*got -0\.1",
        ),
        ({"estimator_events": {"max_bridge_s": -1}}, r"scenario\.estimator_events\.max_bridge_s must be .*>= 0"),
        ({"estimator_events": {"sigma": 1.0}}, r"scenario\.estimator_events\.sigma is not a known key"),
    ],
)
def test_bad_estimator_keys_name_the_key_value_and_range(changes, message):
    with pytest.raises(ValueError, match=message):
        scenario_from_dict({"scenario": {"extends": "sudden-start", **changes}})


def test_overrides_reach_both_sensors():
    sc = load_scenario("sudden-start").with_overrides(
        estimator="kalman",
        estimator_sigma_px=4.0,
        estimator_sigma_classical_px=0.3,
        estimator_accel_psd_m2_s3=0.5,
        estimator_max_bridge_s=0.0,
    )
    s = sc.settings
    assert s.estimator_events == EstimatorConfig(4.0, 0.5, 0.0)
    assert s.estimator_frames == EstimatorConfig(0.3, 0.5, 0.0)


def test_loop_settings_refuse_an_unknown_estimator():
    with pytest.raises(ValueError, match=r"LoopSettings\.estimator must be one of \('none', 'kalman'\)"):
        LoopSettings(estimator="median")
    with pytest.raises(ValueError, match=r"LoopSettings\.estimator_events must be a EstimatorConfig"):
        LoopSettings(estimator_events=5.0)


@pytest.mark.parametrize(
    "flag, value, message",
    [
        ("--estimator-sigma-px", "0", "--estimator-sigma-px must be a finite number > 0 (px), got '0'"),
        ("--estimator-sigma-px", "-3", "--estimator-sigma-px must be a finite number > 0 (px), got '-3'"),
        ("--estimator-sigma-px", "nan", "--estimator-sigma-px must be a finite number > 0 (px), got 'nan'"),
        ("--estimator-sigma-classical-px", "0", "--estimator-sigma-classical-px must be a finite number > 0"),
        ("--estimator-accel-psd", "-1", "--estimator-accel-psd must be a finite number > 0 (m²/s³), got '-1'"),
        ("--estimator-bridge-s", "-0.1", "--estimator-bridge-s must be a finite number >= 0 (s), got '-0.1'"),
    ],
)
def test_bad_estimator_flags_fail_before_the_run(flag, value, message, capsys, tmp_path):
    with pytest.raises(SystemExit) as exc:
        main(["run", "sudden-start", "--estimator", "kalman", flag, value, "--out", str(tmp_path / "r")])
    assert exc.value.code == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "r").exists()


def test_feature_fractions_count_servoing_steps_from_the_onset():
    stage = np.array([1, 1, 2, 2, 2, 2, 3, 3])
    state = np.array([0, 0, 1, 0, 2, 2, 1, 0])  # none, measured, bridged (FEATURE_STATES)
    t = np.arange(8) * 0.1
    assert FEATURE_STATES == ("none", "measured", "bridged")
    assert feature_fractions(stage, state, t, 0.25) == (4 / 5, 2 / 5)  # steps 3..7
    assert feature_fractions(stage, state, t, None) == (4 / 6, 2 / 6)
    assert feature_fractions(stage, state, t, 10.0) == (None, None)


def test_the_estimator_without_bridge_or_feedforward_commands_as_the_measured_features():
    """With no bridge and no feed-forward the filter only watches: the commands, hence the whole run,
    are those of the loop without it (the measured features pass through unchanged)."""
    base = load_scenario("sudden-start").with_overrides(mode="events", duration_s=1.0, lambda_per_s=8.0)
    off = run_scenario(base).trace
    on = run_scenario(base.with_overrides(estimator="kalman", estimator_max_bridge_s=0.0)).trace
    assert (off["stage"] == 2).sum() > 100  # it servoed on features
    np.testing.assert_array_equal(on["q"], off["q"])
    np.testing.assert_array_equal(on["feature_state"], off["feature_state"])
