"""The timeline as a clip (issue 21, item 4), headless: the MP4 reopens with the frame count and size asked
for, its frames change as the run does, and frame k shows the step at start + k × the playback's sim step
(compared with that frame drawn directly), its label that step's sim time. Over the app's own loop on the
sudden start, through its onset (the first run of a fresh checkout pays numba's compile, ~2 min; cached after)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from evservo.io.video import Playback
from evservo_app.logic.clip import ClipFrame, choose_scene, compose_frame, plan_frames, write_clip
from evservo_app.logic.runner import SimRunner
from evservo_app.logic.scenarios import default_settings
from evservo_app.logic.timeline import Timeline
from evservo_app.race.plan import LoopPlan, make_loop_factory

SCENARIO = "sudden-start"
RUN_S = 0.56
"""Past the sudden start's onset (0.5 s): the robot moves within the clip."""
PLAYBACK = Playback(fps_hz=30.0, sim_ms_per_frame=20.0)
LAST_S = 0.1
"""The clip's length (sim s): 0.1 s at 20 ms a frame = 6 frames (both ends in)."""


@pytest.fixture(scope="module")
def run():
    plan = LoopPlan()
    runner = SimRunner(make_loop_factory(lambda: plan), SCENARIO, default_settings(SCENARIO), realtime=False)
    timeline = Timeline()
    runner.add_listener(timeline.add)
    runner.run_steps(round(RUN_S / runner.dt_s))
    return runner, timeline


def read_all(path) -> tuple[float, list[np.ndarray], tuple[int, int]]:
    cap = cv2.VideoCapture(str(path))
    count = cap.get(cv2.CAP_PROP_FRAME_COUNT)
    size = (int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT)), int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)))
    out = []
    while (got := cap.read())[0]:
        out.append(cv2.cvtColor(got[1], cv2.COLOR_BGR2RGB))
    cap.release()
    return count, out, size


def test_the_clip_has_the_frames_asked_for_each_at_its_sim_time(run, tmp_path):
    _, timeline = run
    frames = plan_frames(timeline, PLAYBACK, LAST_S)
    hi = timeline.span[1]
    assert len(frames) == 6
    assert [f.entry.snapshot.sim_time_s for f in frames] == pytest.approx(hi - LAST_S + 0.02 * np.arange(6), abs=1e-9)
    path = tmp_path / "clip.mp4"
    assert write_clip(path, timeline, PLAYBACK, LAST_S) == 6
    count, read, size = read_all(path)
    span = (frames[0].entry.snapshot.sim_time_s, frames[-1].entry.snapshot.sim_time_s)
    t, err, _ = timeline.error_rows()
    direct = [compose_frame(f, span, timeline.markers(), (t, err)) for f in frames]
    assert count == 6 and len(read) == 6 and size == direct[0].shape[:2]
    for k, img in enumerate(read):  # frame k is nearest frame k drawn directly (the codec is lossy)
        d = [np.abs(img.astype(int) - x.astype(int)).mean() for x in direct]
        assert int(np.argmin(d)) == k, d
    changed = (np.abs(read[0].astype(int) - read[-1].astype(int)) > 60).any(axis=2)
    assert changed[40:424, :384].sum() > 100  # the run changes: the event panel differs (px beyond codec noise)


def test_the_time_label_is_the_steps_own_sim_time_to_0_1_ms(run):
    """The header differs between two frames exactly where the label is; a frame of another step's time
    differs from the frame drawn with its own."""
    _, timeline = run
    frame = plan_frames(timeline, PLAYBACK, LAST_S)[2]
    t, err, _ = timeline.error_rows()
    span = timeline.span
    shown = compose_frame(frame, span, (), (t, err))
    label = np.full((40, 220, 3), 30, np.uint8)
    cv2.putText(
        label,
        f"t = {frame.entry.snapshot.sim_time_s:.4f} s",
        (8, 28),
        cv2.FONT_HERSHEY_SIMPLEX,
        0.8,
        (255, 255, 255),
        2,
        cv2.LINE_AA,
    )
    assert np.array_equal(shown[:40, :220], label)


def test_a_3d_view_goes_at_the_left_and_a_note_says_what_is_missing(run):
    _, timeline = run
    frame = plan_frames(timeline, PLAYBACK, LAST_S)[0]
    t, err, _ = timeline.error_rows()
    plain = compose_frame(frame, timeline.span, (), (t, err))
    scene = np.full((300, 400, 3), (10, 200, 10), np.uint8)
    with_3d = compose_frame(frame, timeline.span, (), (t, err), scene=scene)
    assert with_3d.shape[1] == plain.shape[1] + 512 and with_3d.shape[0] == plain.shape[0]
    assert (with_3d[200, 256] == (10, 200, 10)).all()
    noted = compose_frame(frame, timeline.span, (), (t, err), note="panels only: no tab connected")
    assert not np.array_equal(noted[:40], plain[:40])


def test_an_empty_timeline_or_an_unwritable_place_is_a_clear_error(run, tmp_path):
    with pytest.raises(ValueError, match="the timeline is empty"):
        write_clip(tmp_path / "clip.mp4", Timeline(), PLAYBACK)
    _, timeline = run
    with pytest.raises(ValueError, match="does not exist"):
        write_clip(tmp_path / "nowhere" / "clip.mp4", timeline, PLAYBACK, LAST_S)
    with pytest.raises(ValueError, match="length must be > 0 s"):
        write_clip(tmp_path / "clip.mp4", timeline, PLAYBACK, 0.0)
    assert list(tmp_path.iterdir()) == []


def test_a_frame_is_even_sized_for_the_codec(run):
    _, timeline = run
    frame = ClipFrame(0.0, timeline.at(0.0))
    img = compose_frame(frame, timeline.span, (), (np.zeros(0), np.zeros(0)), scene=np.zeros((3, 5, 3), np.uint8))
    assert img.shape[0] % 2 == 0 and img.shape[1] % 2 == 0 and img.dtype == np.uint8


def test_the_3d_view_is_left_out_when_its_renders_would_take_too_long(run):
    _, timeline = run
    frames = plan_frames(timeline, PLAYBACK, LAST_S)
    ticks = iter([0.0, 20.0])  # a fake clock (s): the first render "took" 20 s, 6 frames would take 120 s
    scene, note = choose_scene(lambda e: np.zeros((4, 4, 3), np.uint8), frames, lambda: next(ticks), budget_s=60.0)
    assert scene is None and note == "panels only: the 3D view takes 20.00 s a render, 120 s for 6 frames (over 60 s)"
    ticks = iter([0.0, 0.1])
    calls = []
    scene, note = choose_scene(lambda e: calls.append(e) or np.zeros((4, 4, 3), np.uint8), frames, lambda: next(ticks))
    assert note == "" and [scene(f.entry).shape for f in frames] == [(4, 4, 3)] * 6
    assert len(calls) == 6  # the timed first render is used, not repeated
    assert choose_scene(None, frames, lambda: 0.0) == (None, "panels only: no browser tab to render the 3D view")


def test_a_headless_run_writes_its_clip_and_checks_the_place_first(tmp_path, capsys):
    from evservo_app.cli import main

    path = tmp_path / "run.mp4"
    assert main(["clip", SCENARIO, "--duration", "0.05", "--sim-ms-per-frame", "10", "--out", str(path)]) == 0
    # 0.001 … 0.050 s kept: frames at 0.001, 0.011, 0.021, 0.031, 0.041 s
    assert "5 frames, 30 fps of video, 10 ms of sim per frame" in capsys.readouterr().out
    cap = cv2.VideoCapture(str(path))
    assert cap.get(cv2.CAP_PROP_FRAME_COUNT) == 5
    cap.release()
    assert main(["clip", SCENARIO, "--duration", "0.05", "--out", str(tmp_path / "no" / "x.mp4")]) != 0
    assert "does not exist" in capsys.readouterr().err
