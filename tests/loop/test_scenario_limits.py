"""Scenario files and values that used to mislead, recurse or run forever: each is now a clear
``ValueError`` naming the file (or key), what is wrong and the fix."""

from __future__ import annotations

import pytest

from evservo.loop import builtin
from evservo.loop.scenario import MAX_DURATION_S
from evservo.loop.scenario_toml import MAX_TOML_BYTES, load_scenario, load_toml, scenario_from_dict

pytestmark = pytest.mark.timeout(60)


def test_a_non_utf8_file_names_the_file_and_the_byte(tmp_path):
    f = tmp_path / "latin.toml"
    f.write_bytes('[scenario]\nextends = "sudden-start"\ndescription = "café"\n'.encode("latin-1"))
    with pytest.raises(ValueError, match=r"latin.toml: not UTF-8 text \(byte 54 is 0xe9\); save the file as UTF-8"):
        load_toml(f)


def test_a_folder_named_like_a_scenario_says_it_is_a_folder(tmp_path):
    d = tmp_path / "x.toml"
    d.mkdir()
    with pytest.raises(ValueError, match=r"x.toml is a folder, not a file"):
        load_scenario(d)


@pytest.mark.parametrize("nest", ["[" * 5000 + "]" * 5000, "{a = " * 3000 + "1" + "}" * 3000])
def test_deeply_nested_toml_is_a_clear_error_not_a_recursion_error(tmp_path, nest):
    f = tmp_path / "deep.toml"
    f.write_text(f"[scenario]\nextends = 'sudden-start'\ndescription = {nest}\n")
    with pytest.raises(ValueError, match=r"deep.toml: not a scenario: .* nest too deeply|deep.toml: not valid TOML"):
        load_toml(f)


def test_a_huge_file_is_refused_before_parsing(tmp_path):
    f = tmp_path / "huge.toml"
    f.write_text("# " + "x" * MAX_TOML_BYTES + "\n")
    with pytest.raises(ValueError, match=r"huge.toml is 1,048,579 bytes, more than 1,048,576"):
        load_toml(f)


@pytest.mark.parametrize("duration", [1e300, MAX_DURATION_S * 1.001, float("inf")])
def test_a_duration_past_the_maximum_is_refused_naming_it(duration):
    with pytest.raises(ValueError, match=r"scenario\.duration_s must be > 0 and at most 3600 s \(MAX_DURATION_S"):
        scenario_from_dict({"scenario": {"extends": "sudden-start", "duration_s": duration}})
    with pytest.raises(ValueError, match=r"Scenario\.duration_s must be > 0 and at most 3600 s"):
        builtin("sudden-start").with_overrides(duration_s=duration)
    assert builtin("sudden-start").with_overrides(duration_s=MAX_DURATION_S).duration_s == MAX_DURATION_S


@pytest.mark.parametrize("x, y", [(50.0, 0.0), (0.6, -0.51), (-0.01, 0.0), (1.21, 0.2)])
def test_a_robot_starting_off_the_table_is_refused(x, y):
    robot = {"start_x_m": x, "start_y_m": y, "segments": [{"kind": "wait", "duration_s": 1.0}]}
    with pytest.raises(ValueError, match=r"scenario\.robots\[0\] start .* must be on the table top, x 0\.\.1\.2 m"):
        scenario_from_dict({"scenario": {"extends": "sudden-start", "robots": [robot]}})


def test_the_table_edges_themselves_are_on_the_table():
    robot = {"start_x_m": 1.2, "start_y_m": -0.5, "segments": [{"kind": "wait", "duration_s": 1.0}]}
    sc = scenario_from_dict({"scenario": {"extends": "sudden-start", "robots": [robot]}})
    assert (sc.robots[0].start_x_m, sc.robots[0].start_y_m) == (1.2, -0.5)


@pytest.mark.parametrize(
    "text, message",
    [
        ("scenario = 5\n", r"\[scenario\] must be a table of keys"),
        ("[scenario]\nextends = []\n", r"scenario\.extends must name a built-in scenario"),
        (
            '[scenario]\nextends = "line"\n[[scenario.robots]]\nstart_x_m = 0.5\nstart_y_m = 0\n'
            "segments = [ { kind = [1] } ]\n",
            r"segments\[0\]\.kind must be one of",
        ),
    ],
)
def test_values_of_the_wrong_kind_where_names_are_looked_up_are_clear_errors(tmp_path, text, message):
    """Found by the property tests: a list where a name is looked up in a dict was a TypeError."""
    f = tmp_path / "kinds.toml"
    f.write_text(text)
    with pytest.raises(ValueError, match=message):
        load_toml(f)
