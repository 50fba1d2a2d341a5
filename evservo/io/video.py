"""A sequence of RGB frames → an MP4 file, written atomically (issue 21, item 4: a clip to show).

:func:`write_mp4` feeds OpenCV's ``cv2.VideoWriter`` (fourcc ``mp4v``, MPEG-4 Part 2: what the pip wheels of
OpenCV encode without extra codecs) through :func:`evservo.io.atomic.atomic_write`: the file appears under its
name only once every frame is in it; a writer that cannot open, a frame of the wrong size or any error on the
way leaves nothing behind (nor an old file changed) and raises a ``ValueError`` that says what went wrong.

:class:`Playback` is the clip's clock: ``fps_hz`` frames per second of video, each frame ``sim_ms_per_frame`` ms
of sim time apart, so a clip plays at ``fps_hz × sim_ms_per_frame / 1000`` × sim time (30 fps of 10 ms frames:
0.3 s of sim per second of video, a 3.3 × slow motion).
What is drawn on each frame is the caller's; this module only writes.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .atomic import atomic_write

FOURCC = "mp4v"
"""The codec asked of ``cv2.VideoWriter``: MPEG-4 Part 2, available in OpenCV's own wheels."""


@dataclass(frozen=True)
class Playback:
    """The clip's clock: ``fps_hz`` video frames per second of video (Hz), ``sim_ms_per_frame`` ms of sim time
    between two frames."""

    fps_hz: float = 30.0
    sim_ms_per_frame: float = 10.0

    def __post_init__(self) -> None:
        if not (isinstance(self.fps_hz, (int, float)) and 1.0 <= self.fps_hz <= 120.0):
            raise ValueError(f"fps_hz must be in 1..120 Hz (frames per second of video), got {self.fps_hz!r}")
        if not (isinstance(self.sim_ms_per_frame, (int, float)) and 0.1 <= self.sim_ms_per_frame <= 1000.0):
            raise ValueError(
                f"sim_ms_per_frame must be in 0.1..1000 ms (sim time between two frames), got {self.sim_ms_per_frame!r}"
            )

    @property
    def speed(self) -> float:
        """Sim seconds shown per second of video (× sim time; below 1 is slow motion)."""
        return self.fps_hz * self.sim_ms_per_frame / 1000.0

    def frame_times_s(self, start_s: float, end_s: float) -> np.ndarray:
        """The sim times (s) of the frames from ``start_s`` to ``end_s`` (both in, ``end_s`` within 1e-9 s)."""
        if not end_s >= start_s:
            raise ValueError(f"the clip's span must not end before it starts: {start_s!r} s … {end_s!r} s")
        step = self.sim_ms_per_frame / 1000.0
        n = int(np.floor((end_s - start_s) / step + 1e-9)) + 1
        return start_s + step * np.arange(n)

    def describe(self) -> str:
        per = f"{self.sim_ms_per_frame:g} ms of sim per frame"
        return f"{self.fps_hz:g} fps of video, {per} ({self.speed:.3g} × sim time)"


def _check_frame(frame: object, size: tuple[int, int] | None, k: int) -> np.ndarray:
    a = np.asarray(frame)
    if a.dtype != np.uint8 or a.ndim != 3 or a.shape[2] != 3:
        raise ValueError(f"frame {k} must be an RGB uint8 array (height, width, 3), got {a.dtype} {a.shape}")
    if size is not None and a.shape[:2] != size:
        first = f"{size[1]} × {size[0]} px"
        raise ValueError(f"frame {k} is {a.shape[1]} × {a.shape[0]} px; the clip's first frame is {first}")
    return a


def write_mp4(path: str | os.PathLike, frames: Iterable[np.ndarray], fps_hz: float) -> int:
    """Write ``frames`` (RGB uint8, all one size, even width and height recommended) as an MP4 at ``fps_hz``
    frames per second of video; returns how many frames were written. Atomic (module docstring); a
    ``ValueError`` for no frames, a bad frame or a writer OpenCV cannot open (an unwritable place)."""
    import cv2

    if not (isinstance(fps_hz, (int, float)) and fps_hz > 0):
        raise ValueError(f"fps_hz must be > 0 frames per second of video, got {fps_hz!r}")
    path = Path(path)
    if path.suffix.lower() != ".mp4":
        raise ValueError(f"a clip is an MP4: give a file name ending in .mp4, got {str(path)!r}")
    it = iter(frames)
    try:
        first = _check_frame(next(it), None, 0)
    except StopIteration:
        raise ValueError("no frames to write: the clip would be empty") from None
    size = first.shape[:2]
    try:
        with atomic_write(path, suffix=".mp4") as tmp:
            writer = cv2.VideoWriter(str(tmp), cv2.VideoWriter_fourcc(*FOURCC), float(fps_hz), (size[1], size[0]))
            if not writer.isOpened():
                raise ValueError(f"OpenCV cannot open an MP4 writer ({FOURCC}) for {path}")
            try:
                writer.write(cv2.cvtColor(first, cv2.COLOR_RGB2BGR))
                n = 1
                for frame in it:
                    writer.write(cv2.cvtColor(_check_frame(frame, size, n), cv2.COLOR_RGB2BGR))
                    n += 1
            finally:
                writer.release()
    except OSError as exc:  # the temporary file itself (no such directory is atomic_write's ValueError)
        raise ValueError(f"cannot write the clip {path}: {exc.strerror or exc}") from exc
    return n
