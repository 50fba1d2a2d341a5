"""Sweep grids without running anything: the file's form, how keys resolve, and how runs are keyed."""

from __future__ import annotations

import importlib.metadata

import pytest

import evservo
from evservo.loop import builtin, sudden_start
from evservo.runs.fingerprint import canonical, package_version, run_key
from evservo.runs.grid import Grid, grid_from_dict, load_grid
from evservo.runs.resolve import ScenarioSource
from evservo.runs.sweep import plan_runs
from evservo.world.paths import Cruise, Wait


def _grid(tmp_path, text: str) -> Grid:
    f = tmp_path / "grid.toml"
    f.write_text(text)
    return load_grid(f)


def test_the_issue_grid_expands_to_one_run_per_combination_and_seed(tmp_path):
    grid = _grid(
        tmp_path,
        'scenario = "sudden-start"\nduration_s = 1.0\nseeds = [0, 1]\n'
        '[grid]\nmode = ["events", "classical"]\nspeed_m_s = [0.2, 0.4]\n',
    )
    specs = plan_runs(grid)
    assert [(s.params["mode"], s.params["speed_m_s"], s.params["seed"]) for s in specs] == [
        (m, v, seed) for m in ("events", "classical") for v in (0.2, 0.4) for seed in (0, 1)
    ]
    for s in specs:
        assert s.scenario.settings.mode == s.params["mode"] and s.scenario.seed == s.params["seed"]
        assert s.scenario.target.max_speed_m_s == pytest.approx(s.params["speed_m_s"], rel=1e-12)
        assert s.scenario.duration_s == 1.0 and s.speed_m_s == s.params["speed_m_s"]
    assert len({s.key for s in specs}) == 8


def test_keys_resolve_to_fields_paths_factory_arguments_and_speed():
    src = ScenarioSource("sudden-start")
    sc, speed = src.build(
        {
            "accel_m_s2": 2,  # the factory's argument (an integer for a float: 2.0)
            "dvs_rate_hz": 250.0,  # a Scenario field
            "sensor.threshold_on": 0.3,  # a path from a Scenario field
            "lambda_per_s": 30,  # a LoopSettings field
            "pipeline.classify.tau1_us": 20_000,  # a path from a LoopSettings field
            "stages.lost_hold_s": 0.1,
            "scenario.robots.0.start_x_m": 0.55,  # explicit root and a tuple index
            "speed_m_s": 0.5,
        }
    )
    assert sc.robots[0].segments[1].accel_m_s2 == 2.0 and isinstance(sc.robots[0].segments[1].accel_m_s2, float)
    assert sc.dvs_rate_hz == 250.0 and sc.sensor.threshold_on == 0.3
    assert sc.settings.lambda_per_s == 30.0 and isinstance(sc.settings.lambda_per_s, float)
    assert sc.settings.pipeline.classify.tau1_us == 20_000 and sc.settings.stages.lost_hold_s == 0.1
    assert sc.robots[0].start_x_m == 0.55 and speed == 0.5
    assert sc.target.max_speed_m_s == pytest.approx(0.5)
    assert sc.settings.pipeline.classify.tau2_us == sudden_start().settings.pipeline.classify.tau2_us  # untouched


def test_keys_of_one_dataclass_change_together_so_a_band_can_move_past_its_old_edge():
    """τ1 = 2 s alone is refused (τ1 < τ2 = 1 s by default); with τ2 = 3 s in the same point it is not."""
    src = ScenarioSource("sudden-start")
    with pytest.raises(ValueError, match=r"pipeline\.classify\.tau1_us = 2000000"):
        src.build({"pipeline.classify.tau1_us": 2_000_000})
    sc, _ = src.build({"pipeline.classify.tau1_us": 2_000_000, "pipeline.classify.tau2_us": 3_000_000})
    assert (sc.settings.pipeline.classify.tau1_us, sc.settings.pipeline.classify.tau2_us) == (2_000_000, 3_000_000)


def test_nested_toml_tables_are_dotted_keys_and_a_relative_scenario_path_is_the_grid_files(tmp_path):
    (tmp_path / "mine.toml").write_text('[scenario]\nextends = "arm-still"\nname = "mine"\nduration_s = 0.3\n')
    grid = _grid(tmp_path, 'scenario = "mine.toml"\n[grid]\npipeline.classify.tau1_us = [20000, 30000]\n')
    assert grid.keys == ("pipeline.classify.tau1_us",)
    specs = plan_runs(grid)
    assert [s.scenario.settings.pipeline.classify.tau1_us for s in specs] == [20_000, 30_000]
    assert {s.scenario.name for s in specs} == {"mine"} and [s.params["seed"] for s in specs] == [0, 0]


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ('scenario = "sudden-start"\n[grid]\nmodee = ["events"]\n', "grid key 'modee' is not a key"),
        ('scenario = "sudden-start"\n[grid]\npipeline.classify.tau3_us = [1]\n', "has no field 'tau3_us'"),
        ('scenario = "sudden-start"\n[grid]\nmode = []\n', "grid key 'mode' has an empty list"),
        ('scenario = "sudden-start"\n[grid]\nmode = ["events", "events"]\n', "lists the value 'events' twice"),
        ('scenario = "sudden-start"\n[grid]\nlambda_per_s = [20, -1]\n', "grid key lambda_per_s = -1"),
        ('scenario = "sudden-start"\n[grid]\nsensor.threshold_on = [0.2, 9.0]\n', "sensor.threshold_on = 9.0"),
        ('scenario = "sudden-start"\n[grid]\nspeed_m_s = [0.0]\n', "grid key speed_m_s = 0.0"),
        ('scenario = "sudden-start"\n[grid]\naccel_m_s2 = [-2.0]\n', "grid key accel_m_s2 = -2.0"),
        ('scenario = "sudden-start"\n[grid]\nmode = "events"\n', "mode must be a list of values"),
        ('scenario = "sudden-start"\n[grid]\nseed = [1]\n', "give the seeds as the top-level list"),
        ('scenario = "sudden-start"\nseeds = [-1]\n', "seeds must hold integers >= 0"),
        ('scenario = "sudden-start"\nduration_s = 0\n', "duration_s must be a number > 0"),
        ('scenario = "no-such"\n', "unknown scenario 'no-such'"),
        ('scenario = "sudden-start"\nspeeds = [1]\n', "unknown key 'speeds'"),
        ('scenario = "line"\n[grid]\naccel_m_s2 = [1.0]\n', "grid key 'accel_m_s2' is not a key of scenario 'line'"),
        ('scenario = "sudden-start"\n[grid]\npipeline = [1]\n', "is a table of parameters"),
        ('scenario = "sudden-start"\n[fixed]\nmode = "auto"\n[grid]\nmode = ["events"]\n', "both in [fixed]"),
    ],
)
def test_a_bad_grid_is_one_clear_error_naming_what_is_wrong(tmp_path, text, message):
    with pytest.raises(ValueError) as err:
        plan_runs(_grid(tmp_path, text))
    assert message in str(err.value)
    assert "\n" not in str(err.value)


def test_every_value_is_checked_before_anything_is_returned():
    """The bad value is the last point of the grid: planning still refuses the whole sweep."""
    grid = Grid("sudden-start", axes={"mode": ["auto", "events", "classical", "sideways"]})
    with pytest.raises(ValueError, match="LoopSettings.mode must be one of"):
        plan_runs(grid)


def test_a_run_key_follows_the_resolved_configuration_not_the_grid_names():
    default_gain = builtin("sudden-start").settings.lambda_per_s
    same = plan_runs(Grid("sudden-start", axes={"mode": ["events"]}, fixed={"lambda_per_s": default_gain}))
    default = plan_runs(Grid("sudden-start", axes={"mode": ["events"]}))
    assert same[0].key == default[0].key  # naming the default gain is the same run
    other = plan_runs(Grid("sudden-start", axes={"mode": ["events"]}, fixed={"sensor.threshold_on": 0.21}))
    longer = plan_runs(Grid("sudden-start", axes={"mode": ["events"]}, duration_s=1.0))
    assert len({default[0].key, other[0].key, longer[0].key}) == 3
    sc = default[0].scenario
    assert run_key(sc, sc.duration_s, 0, None, "0.1.0") != run_key(sc, sc.duration_s, 0, None, "0.2.0")


def test_canonical_form_keeps_classes_apart_and_refuses_what_it_cannot_hash():
    assert canonical(Wait(1.0)) != canonical(Cruise(duration_s=1.0))
    assert canonical((1, 2.5, None)) == [1, 2.5, None]
    import enum

    class Colour(enum.Enum):
        RED = 1

    assert canonical(Colour.RED)["value"] == 1 and canonical(Colour.RED) != canonical(1)
    with pytest.raises(TypeError, match=r"scenario\[0\] is a set"):
        canonical(({1},))


def test_the_version_in_run_keys_is_the_packages():
    assert package_version() == evservo.__version__ == importlib.metadata.version("evservo")


def test_grid_from_dict_needs_a_scenario():
    with pytest.raises(ValueError, match="scenario is missing"):
        grid_from_dict({"grid": {"mode": ["auto"]}})


def test_the_example_grid_of_docs_sweeps_plans_as_it_says_and_its_tau1_axis_reaches_the_runs(tmp_path):
    """docs/sweeps.md's example, as printed: 64 runs; every run keeps the user's band (stage 1 would
    re-place it around τ_b and the τ1 axis would change nothing: issue 21) and runs its τ1."""
    from pathlib import Path

    text = (Path(__file__).resolve().parents[2] / "docs" / "sweeps.md").read_text(encoding="utf-8")
    block = text.split("## The grid file\n```toml\n", 1)[1].split("```", 1)[0]
    specs = plan_runs(_grid(tmp_path, block))
    assert len(specs) == 64
    for s in specs:
        st = s.scenario.settings
        assert st.stages.band_fixed_by_user
        assert st.pipeline.classify.tau1_us == s.params["pipeline.classify.tau1_us"]
    assert {s.scenario.settings.pipeline.classify.tau1_us for s in specs} == {20_000, 50_000}
