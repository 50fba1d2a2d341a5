"""Latency toward the target (evservo/runs/latency.py) on a synthetic start whose answers are worked
out by hand: the target starts along +y at the onset, the camera first backs off, then follows."""

from __future__ import annotations

import numpy as np
import pytest

from evservo.runs.latency import (
    backward_excursion_m,
    first_toward_command_s,
    motion_direction,
    toward_motion_s,
)

DT = 0.001
T = np.arange(0.0, 0.5, DT)
ONSET = 0.1
U = np.array([0.6, 0.8])  # the target's direction of motion (a unit vector, not along an axis)


def _start():
    tau = np.clip(T - ONSET, 0.0, None)
    target = np.array([0.5, 0.3]) + np.outer(0.5 * 5.0 * tau**2, U)  # 5 m/s² from the onset
    # the camera's velocity along U: 0 until 10 ms after the onset, -0.2 m/s for 10 ms (backwards),
    # then +0.5 m/s; across U it moves at 0.3 m/s throughout (a command across is no response)
    k = np.rint((T - ONSET) / DT)  # whole steps since the onset (no float edge at the phase boundaries)
    along_v = np.where(k < 10, 0.0, np.where(k < 20, -0.2, 0.5))
    across = np.array([-U[1], U[0]])
    v = np.outer(along_v, U) + 0.3 * across
    cam = np.array([0.5, 0.3]) + np.cumsum(v, axis=0) * DT
    return target, cam, v


def test_direction_is_the_targets_own():
    target, _, _ = _start()
    assert motion_direction(T, target, ONSET) == pytest.approx(U, abs=1e-6)


def test_first_toward_command_skips_the_backward_and_sideways_commands():
    target, _, v = _start()
    # commands are the velocities: the first with >= 1 cm/s along U is the +0.5 m/s one at onset + 20 ms
    assert first_toward_command_s(T, v, target, ONSET) == pytest.approx(0.020, abs=1.5 * DT)


def test_first_2mm_toward_and_the_backward_excursion():
    target, cam, _ = _start()
    # back 0.2 m/s × 10 ms = 2 mm, then +0.5 m/s: 4 mm to make up (2 mm back + 2 mm forward) = 8 ms
    assert toward_motion_s(T, cam, target, ONSET) == pytest.approx(0.028, abs=1.5 * DT)
    assert backward_excursion_m(T, cam, target, ONSET) == pytest.approx(0.002, abs=1e-9)


def test_no_onset_or_no_motion_gives_none():
    target, cam, v = _start()
    assert first_toward_command_s(T, v, target, None) is None
    still = np.tile(target[0], (T.size, 1))
    assert toward_motion_s(T, cam, still, ONSET) is None
    assert backward_excursion_m(T, cam, still, ONSET) is None
