"""The frame camera's pipeline: exposure windows, motion blur as the mean over the exposure, and the
delay until a frame's features exist."""

from __future__ import annotations

import numpy as np
import pytest

from evservo.world.frame_camera import DEFAULT_DELAY_S, TRANSFER_S, FrameCameraConfig, FrameExposure


def test_the_default_delay_is_half_the_exposure_plus_transfer_and_processing():
    cfg = FrameCameraConfig()
    assert TRANSFER_S == pytest.approx(1280 * 1024 / 125e6)  # a full MC1324 frame over GigE
    assert cfg.delay_s == pytest.approx(DEFAULT_DELAY_S) == pytest.approx(0.005 + 0.0104858 + 0.005, abs=1e-6)
    assert cfg.delay_frames == pytest.approx(DEFAULT_DELAY_S * 30)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"frame_rate_hz": 0.0}, "frame_rate_hz must be in"),
        ({"frame_rate_hz": -30.0}, "frame_rate_hz must be in"),
        ({"exposure_s": 0.05}, r"exposure_s must be in \(0, 0.0333"),
        ({"exposure_s": 0.02, "delay_s": 0.009}, r"delay_s .* at least half the exposure \(20 ms\)"),
        ({"blur_step_px": 0.0}, "blur_step_px"),
    ],
)
def test_bad_pipelines_are_clear_errors(kwargs, match):
    with pytest.raises(ValueError, match=match):
        FrameCameraConfig(**kwargs)


def _run(exposure: FrameExposure, value_at, moved_px: float, t_end_s: float, step_s: float):
    """Step the exposure at every loop step; images are uniform at ``value_at(t)``."""
    frames = []
    for k in range(int(round(t_end_s / step_s)) + 1):
        t = k * step_s
        if exposure.wants_render(t, moved_px):
            frame = exposure.add(t, np.full((2, 2, 3), value_at(t)))
            if frame is not None:
                frames.append(frame)
    return frames


def test_frames_come_at_the_frame_rate_and_exist_from_midpoint_plus_delay():
    cfg = FrameCameraConfig(frame_rate_hz=50.0, exposure_s=0.008, delay_s=0.03)
    frames = _run(FrameExposure(cfg, 1e-3), lambda t: 100.0, 0.0, 0.2, 1e-3)
    assert [f.index for f in frames] == list(range(10))
    for f in frames:
        assert f.mid_s == pytest.approx(f.index / 50.0 + 0.004)
        assert f.ready_s == pytest.approx(f.mid_s + 0.03)


def test_blur_is_the_mean_over_the_exposure():
    """A scene brightening linearly in time gives, averaged over the exposure, its value at the
    exposure's midpoint, whether the exposure took two renders (still) or one per step (moving)."""
    cfg = FrameCameraConfig(frame_rate_hz=25.0, exposure_s=0.02, delay_s=0.02)
    ramp = lambda t: 2000.0 * t  # noqa: E731 (grey levels per s)
    for moved in (0.0, 5.0):
        frames = _run(FrameExposure(cfg, 1e-3), ramp, moved, 0.4, 1e-3)
        for f in frames:
            assert f.image[0, 0, 0] == pytest.approx(min(255, round(ramp(f.mid_s))), abs=1)
        assert {f.renders for f in frames} == ({2} if moved == 0.0 else {21})


def test_a_camera_not_needed_starts_with_the_next_frame():
    cfg = FrameCameraConfig(frame_rate_hz=30.0, exposure_s=0.01, delay_s=0.02)
    exp = FrameExposure(cfg, 1e-3)
    exp.skip_to(0.05)
    start, _ = exp.current_window()
    assert start == pytest.approx(2 / 30)
