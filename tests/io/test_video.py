"""The MP4 writer (issue 21, item 4): a clip reopens with OpenCV at the frame count and size asked for, its
frames are the ones given (within the codec's loss), and a writer that cannot write leaves nothing behind."""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np
import pytest

from evservo.io.video import Playback, write_mp4

H, W = 64, 96


def frames(n: int) -> list[np.ndarray]:
    """``n`` frames that differ: a white square walking across a grey background."""
    out = []
    for k in range(n):
        img = np.full((H, W, 3), 90, np.uint8)
        x = 4 + 6 * k
        img[20:40, x : x + 20] = (250, 40, 40)
        out.append(img)
    return out


def read_all(path) -> tuple[float, list[np.ndarray], tuple[int, int]]:
    cap = cv2.VideoCapture(str(path))
    count = cap.get(cv2.CAP_PROP_FRAME_COUNT)
    size = (int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT)), int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)))
    out = []
    while True:
        ok, bgr = cap.read()
        if not ok:
            break
        out.append(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))
    cap.release()
    return count, out, size


def test_a_clip_reopens_with_the_frames_asked_for(tmp_path):
    path = tmp_path / "clip.mp4"
    given = frames(12)
    assert write_mp4(path, iter(given), fps_hz=30.0) == 12
    count, read, size = read_all(path)
    assert count == 12 and len(read) == 12 and size == (H, W)
    for k, img in enumerate(read):  # each frame is nearest the one given at its place (lossy codec)
        d = [np.abs(img.astype(int) - g.astype(int)).mean() for g in given]
        assert int(np.argmin(d)) == k
    assert not any(p.name.startswith(".") for p in tmp_path.iterdir())  # no temporary file left


def test_an_unwritable_place_leaves_nothing_and_says_so(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        write_mp4(tmp_path / "no" / "clip.mp4", frames(3), 30.0)
    locked = tmp_path / "locked"
    locked.mkdir()
    os.chmod(locked, 0o500)
    try:  # a read-only directory (root writes anywhere: then /proc, which refuses files even to root)
        place = locked if not os.access(locked, os.W_OK) else Path("/proc")
        with pytest.raises(ValueError, match="cannot write the clip"):
            write_mp4(place / "evservo-clip.mp4", frames(3), 30.0)
        assert list(locked.iterdir()) == [] and not (place / "evservo-clip.mp4").exists()
    finally:
        os.chmod(locked, 0o700)


def test_a_bad_frame_midway_leaves_nothing_and_keeps_an_old_clip(tmp_path):
    path = tmp_path / "clip.mp4"
    write_mp4(path, frames(2), 30.0)
    old = path.read_bytes()
    bad = frames(3) + [np.zeros((H, W + 2, 3), np.uint8)]
    with pytest.raises(ValueError, match="frame 3 is 98 × 64 px; the clip's first frame is 96 × 64 px"):
        write_mp4(path, bad, 30.0)
    assert path.read_bytes() == old and sorted(p.name for p in tmp_path.iterdir()) == ["clip.mp4"]


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda p: write_mp4(p, [], 30.0), "no frames"),
        (lambda p: write_mp4(p.with_suffix(".avi"), frames(1), 30.0), "ending in .mp4"),
        (lambda p: write_mp4(p, [np.zeros((4, 4), np.uint8)], 30.0), "RGB uint8"),
        (lambda p: write_mp4(p, frames(1), 0), "fps_hz must be > 0"),
    ],
)
def test_bad_input_is_a_clear_error(tmp_path, call, match):
    with pytest.raises(ValueError, match=match):
        call(tmp_path / "clip.mp4")
    assert list(tmp_path.iterdir()) == []


def test_the_playback_clock_states_its_units():
    pb = Playback(fps_hz=30.0, sim_ms_per_frame=10.0)
    assert pb.speed == pytest.approx(0.3)  # sim s per s of video
    assert np.allclose(pb.frame_times_s(0.5, 0.55), [0.5, 0.51, 0.52, 0.53, 0.54, 0.55])
    assert "30 fps of video, 10 ms of sim per frame" in pb.describe()
    with pytest.raises(ValueError, match="sim_ms_per_frame must be in 0.1..1000 ms"):
        Playback(sim_ms_per_frame=0)
    with pytest.raises(ValueError, match="fps_hz must be in 1..120 Hz"):
        Playback(fps_hz=500)
