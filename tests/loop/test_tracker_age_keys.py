"""The event tracker's minimum tracked age (``TrackerConfig.tracked_min_age_taus``) as a scenario key and a
command-line flag: the default, the value reaching the tracker the loop runs, the old rule (0) selectable,
and bad values refused before anything runs, naming the key or the flag and the valid range."""

from __future__ import annotations

import pytest

from evservo.cli import main
from evservo.cli.main import build_parser
from evservo.loop import builtin
from evservo.loop.overrides import override_scenario
from evservo.loop.scenario_dump import scenario_to_toml
from evservo.loop.scenario_toml import scenario_from_dict, scenario_from_text
from evservo.pipeline.tracker_config import TrackerConfig


def _toml(**keys):
    return scenario_from_dict({"scenario": {"extends": "sudden-start", **keys}})


def test_the_default_is_one_position_time_constant():
    assert TrackerConfig().tracked_min_age_taus == 1.0


def test_the_toml_key_reaches_the_tracker_and_reads_back():
    sc = _toml(source="tracker", pipeline={"tracker": {"tracked_min_age_taus": 0}})
    assert sc.settings.pipeline.tracker.tracked_min_age_taus == 0.0  # an integer is a number
    assert scenario_from_text(scenario_to_toml(sc), "x.toml") == sc


@pytest.mark.parametrize(
    ("value", "message"),
    [
        (-0.5, r"scenario\.pipeline\.tracker\.tracked_min_age_taus must be in \[0\.0, 100\.0\], got -0\.5"),
        (1e3, r"scenario\.pipeline\.tracker\.tracked_min_age_taus must be in \[0\.0, 100\.0\], got 1000\.0"),
        ("long", r"scenario\.pipeline\.tracker\.tracked_min_age_taus must be a number, got 'long'"),
    ],
)
def test_bad_toml_values_are_refused_naming_the_key(value, message):
    with pytest.raises(ValueError, match=message):
        _toml(pipeline={"tracker": {"tracked_min_age_taus": value}})


def _scenario(*flags):
    from evservo.cli.main import _scenario as build

    return build(build_parser().parse_args(["run", "sudden-start", *flags]))


def test_the_flag_reaches_the_tracker_with_or_without_a_tracker_config():
    assert _scenario("--source", "tracker").settings.pipeline.tracker is None  # the loop runs the defaults
    sc = _scenario("--source", "tracker", "--tracker-min-age-taus", "0")
    assert sc.settings.pipeline.tracker == TrackerConfig(tracked_min_age_taus=0.0)
    given = override_scenario(
        builtin("sudden-start"), {"source": "tracker", "pipeline.tracker": TrackerConfig(switch_ratio=2.0)}
    )
    kept = given.with_overrides(tracked_min_age_taus=2.5).settings.pipeline.tracker
    assert (kept.switch_ratio, kept.tracked_min_age_taus) == (2.0, 2.5)  # the file's other tracker keys stay


@pytest.mark.parametrize("value", ["-1", "101", "nan", "inf", "soon"])
def test_bad_flags_are_refused_before_the_run_naming_the_flag(value, capsys, tmp_path):
    with pytest.raises(SystemExit) as exc:
        main(["run", "sudden-start", "--out", str(tmp_path / "o"), "--tracker-min-age-taus", value])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert f"--tracker-min-age-taus must be a number in [0, 100] (position time constants), got '{value}'" in err
    assert not (tmp_path / "o").exists()
