"""The rotation rule, its threshold and the arm's limit scaling as scenario keys and command-line
flags: the defaults, each choice reaching the settings, and bad values refused before anything runs,
naming the key, the value and the valid range."""

from __future__ import annotations

import pytest

from evservo.cli import main
from evservo.cli.main import build_parser
from evservo.loop import builtin
from evservo.loop.scenario_toml import scenario_from_dict


def _toml(**keys):
    return scenario_from_dict({"scenario": {"extends": "sudden-start", **keys}})


def test_the_defaults_are_the_gate_and_separate_scaling():
    s = builtin("sudden-start").settings
    assert (s.rotation_rule, s.axis_confidence_min, s.arm.limit_scaling) == ("gated", 0.5, "separate")


def test_toml_keys_reach_the_settings():
    s = _toml(rotation_rule="always", axis_confidence_min=0.8, arm={"limit_scaling": "together"}).settings
    assert (s.rotation_rule, s.axis_confidence_min, s.arm.limit_scaling) == ("always", 0.8, "together")
    assert _toml(axis_confidence_min=1).settings.axis_confidence_min == 1.0  # an integer is a number


@pytest.mark.parametrize(
    ("keys", "message"),
    [
        ({"axis_confidence_min": 1.5}, r"axis_confidence_min must be a number in \[0, 1\].*got 1\.5"),
        ({"axis_confidence_min": -0.2}, r"axis_confidence_min must be a number in \[0, 1\].*got -0\.2"),
        ({"axis_confidence_min": "high"}, r"scenario\.axis_confidence_min must be a number, got 'high'"),
        ({"rotation_rule": "sometimes"}, r"rotation_rule must be one of \('gated', 'always', 'never'\).*'sometimes'"),
        ({"arm": {"limit_scaling": "both"}}, r"scenario\.arm\.limit_scaling must be one of \('separate', 'together'\)"),
        ({"arm": {"no_such_key": 1}}, r"scenario\.arm\.no_such_key is not a known key"),
    ],
)
def test_bad_toml_values_are_refused_naming_the_key_and_range(keys, message):
    with pytest.raises(ValueError, match=message):
        _toml(**keys)


def test_flags_reach_the_scenario():
    from evservo.cli.main import _scenario

    args = build_parser().parse_args(
        [
            "run",
            "sudden-start",
            "--rotation-rule",
            "never",
            "--axis-confidence-min",
            "0.3",
            "--limit-scaling",
            "together",
        ]
    )
    s = _scenario(args).settings
    assert (s.rotation_rule, s.axis_confidence_min, s.arm.limit_scaling) == ("never", 0.3, "together")
    untouched = _scenario(build_parser().parse_args(["run", "sudden-start"])).settings
    assert (untouched.rotation_rule, untouched.arm.limit_scaling) == ("gated", "separate")


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--axis-confidence-min", "1.2"], "--axis-confidence-min must be a number in [0, 1]"),
        (["--axis-confidence-min", "nan"], "--axis-confidence-min must be a number in [0, 1]"),
        (["--axis-confidence-min", "half"], "--axis-confidence-min must be a number in [0, 1], got 'half'"),
        (["--rotation-rule", "sometimes"], "invalid choice: 'sometimes'"),
        (["--limit-scaling", "both"], "invalid choice: 'both'"),
    ],
)
def test_bad_flags_are_refused_before_the_run(flags, message, capsys, tmp_path):
    with pytest.raises(SystemExit) as exc:
        main(["run", "sudden-start", "--out", str(tmp_path / "o"), *flags])
    assert exc.value.code == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "o").exists()
