"""A clip of a headless run (issue 21, item 4): the app's loop runs a scenario unpaced, its timeline keeps
the last 10 s, and :func:`evservo_app.logic.clip.write_clip` writes them (or the last ``last_s``) as an MP4 of
the panels, the time and the markers. No viser and no browser, so no 3D view (the clip says so).

``evservo clip SCENARIO --out FILE.mp4`` (:mod:`evservo_app.cli`) and the report call :func:`record_clip`.
"""

from __future__ import annotations

from pathlib import Path

from evservo.io.atomic import check_writable_file
from evservo.io.video import Playback

from .logic.clip import write_clip
from .logic.runner import SimRunner
from .logic.scenarios import default_settings
from .logic.timeline import Timeline
from .race.plan import LoopPlan, make_loop_factory

HEADLESS_NOTE = "panels only: a headless run has no browser to render the 3D view"


def record_clip(
    scenario: str, duration_s: float, path: str | Path, playback: Playback | None = None, last_s: float | None = None
) -> int:
    """Run ``scenario`` for ``duration_s`` sim seconds and write its clip to ``path`` (.mp4); returns the
    number of frames. The place is checked before the run (a ``ValueError`` naming it), so no run is lost."""
    if not duration_s > 0:
        raise ValueError(f"duration_s must be > 0 s of sim time, got {duration_s!r}")
    check_writable_file(path, "clip")
    plan = LoopPlan()
    runner = SimRunner(make_loop_factory(lambda: plan), scenario, default_settings(scenario), realtime=False)
    timeline = Timeline()
    runner.add_listener(timeline.add)
    runner.run_steps(max(1, round(duration_s / runner.dt_s)))
    if runner.published.error:
        raise RuntimeError(f"the run of {scenario!r} failed: {runner.published.error}")
    return write_clip(path, timeline, playback, last_s, note=HEADLESS_NOTE)
