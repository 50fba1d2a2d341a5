"""Each event source runs its own gain: a change of source (or robot top) without a λ carries the source's
map-picked gain (evservo.loop.gains), through every way a run is set up: the command line's overrides,
scenario files, the race's arms. A λ that is given is kept."""

from __future__ import annotations

import pytest

from evservo.control.stages import EVENT_SOURCES
from evservo.loop import LoopSettings, builtin
from evservo.loop.gains import SOURCE_GAIN_PER_S, source_gain_per_s
from evservo.loop.scenario_dump import scenario_to_toml
from evservo.loop.scenario_toml import scenario_from_text
from evservo.world.assets import ROBOT_TOPS
from evservo_app.race.loop import AVF, FRAMES, TRACKER, side_settings


def test_every_source_has_a_gain_on_every_top():
    assert set(SOURCE_GAIN_PER_S) == {(s, t) for s in EVENT_SOURCES for t in ROBOT_TOPS}
    assert all(g > 0 for g in SOURCE_GAIN_PER_S.values())


def test_the_defaults_are_the_avf_s_own_gain_on_each_top():
    assert LoopSettings().source == "avf"
    assert builtin("sudden-start").settings.lambda_per_s == source_gain_per_s("avf", "two_tone")
    textured = builtin("sudden-start-textured")
    assert textured.settings.lambda_per_s == source_gain_per_s("avf", "textured")


@pytest.mark.parametrize("name", ["sudden-start", "sudden-start-textured"])
def test_an_override_of_the_source_carries_its_gain_unless_a_gain_is_given(name):
    sc = builtin(name)
    tracked = sc.with_overrides(source="tracker")
    assert tracked.settings.lambda_per_s == source_gain_per_s("tracker", sc.robot_top)
    assert sc.with_overrides(source="tracker", lambda_per_s=7.0).settings.lambda_per_s == 7.0
    back = tracked.with_overrides(source="avf")
    assert back.settings.lambda_per_s == sc.settings.lambda_per_s


def test_an_override_that_keeps_the_source_keeps_the_gain():
    sc = builtin("sudden-start").with_overrides(lambda_per_s=12.0)
    assert sc.with_overrides(source="avf", seed=3).settings.lambda_per_s == 12.0
    assert sc.with_overrides(mode="events").settings.lambda_per_s == 12.0


def test_a_change_of_top_carries_the_gain_of_the_source_on_it():
    sc = builtin("sudden-start")
    assert sc.settings.lambda_per_s != source_gain_per_s("avf", "textured")  # else the test shows nothing
    from evservo.loop.overrides import override_scenario

    moved = override_scenario(sc, {"robot_top": "textured"})
    assert moved.settings.lambda_per_s == source_gain_per_s("avf", "textured")


def test_a_scenario_file_naming_a_source_and_no_gain_runs_the_source_s_gain():
    sc = scenario_from_text('[scenario]\nextends = "sudden-start"\nsource = "tracker"\n')
    assert sc.settings.lambda_per_s == source_gain_per_s("tracker", "two_tone")
    given = scenario_from_text('[scenario]\nextends = "sudden-start"\nsource = "tracker"\nlambda_per_s = 3\n')
    assert given.settings.lambda_per_s == 3.0
    kept = scenario_from_text('[scenario]\nextends = "sudden-start-textured"\nseed = 2\n')
    assert kept.settings.lambda_per_s == source_gain_per_s("avf", "textured")


def test_a_written_scenario_reads_back_with_its_own_gain():
    """A scenario written out names its λ, so reading it back keeps a gain the user chose for the source."""
    sc = builtin("sudden-start").with_overrides(source="tracker", lambda_per_s=5.0)
    assert scenario_from_text(scenario_to_toml(sc)).settings.lambda_per_s == 5.0


def test_bad_source_or_top_is_named():
    with pytest.raises(ValueError, match="source must be one of"):
        source_gain_per_s("sonar", "two_tone")
    with pytest.raises(ValueError, match="robot_top must be one of"):
        LoopSettings().with_source("avf", "checkered")


def test_a_race_arm_on_another_source_runs_that_source_s_gain():
    """The default race pits the tracker against the frame camera under the AVF's settings: the tracker arm
    runs its own gain, the arm on the settings' source (here the frame camera's, unused in classical mode)
    keeps the user's λ."""
    s = LoopSettings(lambda_per_s=6.0)
    tracker = side_settings(s, TRACKER, "textured")
    assert (tracker.mode, tracker.source) == ("events", "tracker")
    assert tracker.lambda_per_s == source_gain_per_s("tracker", "textured")
    assert side_settings(s, AVF, "textured").lambda_per_s == 6.0
    assert side_settings(s, FRAMES, "textured").mode == "classical"
    mine = side_settings(s.with_source("tracker", "two_tone"), TRACKER, "two_tone")
    assert mine.lambda_per_s == source_gain_per_s("tracker", "two_tone")
