"""The image-motion probe against the pinhole model: a robot moving by d at depth Z moves f·d/Z pixels."""

from __future__ import annotations

import numpy as np
import pytest

from evservo.loop.image_motion import MotionProbe

F_PX = 100.0
K = np.array([[F_PX, 0.0, 63.5], [0.0, F_PX, 63.5], [0.0, 0.0, 1.0]])
DOWN = np.array([[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])  # optical axis straight down


def _pose(x, y, z):
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = DOWN, (x, y, z)
    return T


def test_a_translating_robot_moves_by_f_d_over_z():
    probe = MotionProbe(K, (128, 128), [np.array([[0.0, 0.0, 0.06]])])
    T = _pose(0.6, 0.0, 0.6)
    moved = probe.displacement_px(T, [(0.6, 0.0, 0.0)], T, [(0.6 + 0.003, 0.0, 0.0)])
    assert moved == pytest.approx(F_PX * 0.003 / 0.54, rel=1e-9)


def test_the_cameras_own_motion_moves_the_table():
    probe = MotionProbe(K, (128, 128), [])
    moved = probe.displacement_px(_pose(0.6, 0.0, 0.6), [], _pose(0.6, 0.002, 0.6), [])
    assert moved == pytest.approx(F_PX * 0.002 / 0.6, rel=1e-6)


def test_nothing_moves_nothing():
    probe = MotionProbe(K, (128, 128), [np.array([[0.05, 0.02, 0.06], [-0.05, 0.0, 0.0]])])
    T = _pose(0.6, 0.1, 0.6)
    assert probe.displacement_px(T, [(0.6, 0.0, 0.3)], T, [(0.6, 0.0, 0.3)]) == pytest.approx(0.0, abs=1e-9)
