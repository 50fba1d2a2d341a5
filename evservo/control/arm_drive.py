"""The PA10's drive: how a joint-velocity command reaches the arm.

The arm's servo controller takes a new joint-velocity command every ``command_period_s`` and
holds it in between (both sensors' servos pay this cycle alike). The command is kept within the
joint speed limits (by :func:`evservo.control.arm.scale_to_joint_limits`, one factor for the whole
vector) and, when ``accel_limits_rad_s2`` is given, its change per cycle within those accelerations
(again one factor for the whole change, so the direction of the change is kept). The joints' torques
are the URDF's efforts, applied by the physics (:class:`evservo.world.World`): with them the arm
reaches a commanded speed only as fast as its motors and inertia allow.

Figures for the PA10-7C (Mitsubishi Heavy Industries):

- speed limits: S1, S2 1 rad/s (57°/s); S3, E1 2 rad/s (114°/s); E2, W1, W2 2π rad/s (360°/s), in the
  URDF (``assets/urdf/make_urdf.py``), the catalogue figures as widely quoted; MHI's primary data sheet
  was not available to check them;
- torques: 232, 232, 100, 100, 14.5, 14.5, 14.5 N·m (the URDF's efforts; the rated torques used in
  published PA10 dynamic models, not checked against MHI's sheet);
- accelerations: no published limit was found; by default none beyond what the torques give
  (``accel_limits_rad_s2 = None``, an assumption);
- command cycle: 2 ms (an assumption: the servo cycle quoted for the PA10's motion control board in
  this project's issue 10, not verified against MHI's documents).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

PA10_COMMAND_PERIOD_S = 0.002
"""2 ms: the PA10 servo's command cycle (an assumption, see the module docstring)."""


@dataclass(frozen=True)
class ArmDriveConfig:
    """``command_period_s`` (s): the arm takes a new command this often and holds it in between;
    ``accel_limits_rad_s2``: 7 joint accelerations (rad/s²) the command's change may not exceed, or
    None (only the torques bound it)."""

    command_period_s: float = PA10_COMMAND_PERIOD_S
    accel_limits_rad_s2: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        if not (isinstance(self.command_period_s, (int, float)) and 1e-4 <= self.command_period_s <= 0.1):
            raise ValueError(
                f"ArmDriveConfig.command_period_s must be in [0.0001, 0.1] s, got {self.command_period_s!r}"
            )
        if self.accel_limits_rad_s2 is not None:
            a = tuple(float(v) for v in self.accel_limits_rad_s2)
            if len(a) != 7 or not all(math.isfinite(v) and v > 0 for v in a):
                raise ValueError(
                    "ArmDriveConfig.accel_limits_rad_s2 must be 7 joint accelerations > 0 (rad/s²) or "
                    f"None, got {self.accel_limits_rad_s2!r}"
                )
            object.__setattr__(self, "accel_limits_rad_s2", a)


def limit_acceleration(qdot_new, qdot_old, accel_limits_rad_s2, period_s: float) -> np.ndarray:
    """``qdot_old + k (qdot_new − qdot_old)`` with one factor ``k ≤ 1`` so that no joint's speed changes
    by more than its acceleration limit × ``period_s`` (rad/s); ``qdot_new`` itself when no limit."""
    qdot_new = np.asarray(qdot_new, dtype=float)
    if accel_limits_rad_s2 is None:
        return qdot_new
    change = qdot_new - np.asarray(qdot_old, dtype=float)
    allowed = np.asarray(accel_limits_rad_s2, dtype=float) * period_s
    ratio = float(np.max(np.abs(change) / allowed))
    return qdot_new if ratio <= 1.0 else np.asarray(qdot_old, dtype=float) + change / ratio
