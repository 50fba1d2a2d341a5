"""Latency that counts the right way (issue 18, item 3): a response is motion toward the target.

All three figures are measured after the target's motion onset, along the target's true direction of
motion (the simulation's ground truth): :func:`motion_direction`, the unit vector (world x, y) from the
target's place at the onset to its place once it has moved :data:`DIRECTION_BASE_M`.

- :func:`first_toward_command_s`: onset → the first command whose camera velocity (world frame)
  has a component of at least :data:`TOWARD_COMMAND_M_S` along that direction;
- :func:`toward_motion_s`: onset → the camera has moved :data:`TOWARD_MOTION_M` along it from its
  place at the onset;
- :func:`backward_excursion_m`: the camera's largest displacement against it (m, >= 0) after the onset.
"""

from __future__ import annotations

import numpy as np

TOWARD_COMMAND_M_S = 0.01
"""A command counts as a response toward the target from this component along the target's motion
(m/s; issue 18: 1 cm/s, the same size as :data:`evservo.runs.run.COMMAND_SPEED_M_S`)."""
TOWARD_MOTION_M = 0.002
"""Camera motion toward the target that counts as the arm's response (m; issue 18: the first 2 mm,
the size of :data:`evservo.runs.run.MOTION_THRESHOLD_M`)."""
DIRECTION_BASE_M = 0.001
"""The target's direction of motion is read over its first this much of travel (m; an assumption: far
above the float error of its pose, short enough to be the direction of its start)."""


def _onset_index(time_s: np.ndarray, onset_s: float | None) -> int | None:
    if onset_s is None:
        return None
    after = np.flatnonzero(time_s >= onset_s - 1e-9)
    return int(after[0]) if after.size else None


def motion_direction(time_s, target_xy_m, onset_s: float | None) -> np.ndarray | None:
    """The target's direction of motion (unit (2,) world x, y) over its first :data:`DIRECTION_BASE_M`
    after ``onset_s``; None when there is no onset or it never moves that far."""
    t, xy = np.asarray(time_s, dtype=float), np.asarray(target_xy_m, dtype=float)
    i0 = _onset_index(t, onset_s)
    if i0 is None:
        return None
    d = xy[i0:] - xy[i0]
    far = np.flatnonzero(np.linalg.norm(d, axis=1) >= DIRECTION_BASE_M)
    if far.size == 0:
        return None
    v = d[far[0]]
    return v / np.linalg.norm(v)


def first_toward_command_s(
    time_s, command_xy_m_s, target_xy_m, onset_s: float | None, threshold_m_s: float = TOWARD_COMMAND_M_S
) -> float | None:
    """Seconds from ``onset_s`` to the first step whose commanded camera velocity (``command_xy_m_s``
    (n, 2), world x, y, m/s) has a component of at least ``threshold_m_s`` along the target's direction
    of motion; None when there is no onset, no motion or no such command."""
    t = np.asarray(time_s, dtype=float)
    u = motion_direction(t, target_xy_m, onset_s)
    if u is None:
        return None
    along = np.asarray(command_xy_m_s, dtype=float) @ u
    hit = np.flatnonzero((t >= onset_s - 1e-9) & (along >= threshold_m_s))
    return float(t[hit[0]] - onset_s) if hit.size else None


def _camera_along(t, camera_xy_m, target_xy_m, onset_s):
    u = motion_direction(t, target_xy_m, onset_s)
    if u is None:
        return None, None
    i0 = _onset_index(t, onset_s)
    cam = np.asarray(camera_xy_m, dtype=float)
    return i0, (cam[i0:] - cam[i0]) @ u


def toward_motion_s(
    time_s, camera_xy_m, target_xy_m, onset_s: float | None, threshold_m: float = TOWARD_MOTION_M
) -> float | None:
    """Seconds from ``onset_s`` to the first step at which the camera (``camera_xy_m`` (n, 2), world, m)
    has moved ``threshold_m`` along the target's direction of motion from its place at the onset."""
    t = np.asarray(time_s, dtype=float)
    i0, along = _camera_along(t, camera_xy_m, target_xy_m, onset_s)
    if along is None:
        return None
    hit = np.flatnonzero(along >= threshold_m)
    return float(t[i0 + hit[0]] - onset_s) if hit.size else None


def backward_excursion_m(time_s, camera_xy_m, target_xy_m, onset_s: float | None) -> float | None:
    """The camera's largest displacement against the target's direction of motion after ``onset_s``
    (m, >= 0: 0 when it never moved backwards); None when there is no onset or no motion."""
    t = np.asarray(time_s, dtype=float)
    _, along = _camera_along(t, camera_xy_m, target_xy_m, onset_s)
    if along is None:
        return None
    return float(max(0.0, -np.min(along)))
