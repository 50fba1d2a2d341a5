"""The arm's joint positions at any time of the loop: pybullet steps the arm in chunks of the drive's
command period, each under the one command the drive holds over it, and the joint positions between
two chunk ends are interpolated linearly (over 2 ms the arm moves by far less than a pixel's worth
from a straight line: its acceleration, bounded by the torques, bends the path by about a·dt²/8,
some 10 µm at the camera).

Times in s, joint positions in rad. Causal: the motion over a chunk depends only on the command
latched at its start, which the loop computed from what it had seen by then.
"""

from __future__ import annotations

import math

import numpy as np

MAX_PHYSICS_DT_S = 2e-3
"""pybullet steps at most this long (s): the PA10's command cycle (a command is held over it); pybullet's
own default step is 1/240 s (4.2 ms)."""


class ArmMotion:
    """``world``: the :class:`~evservo.world.World`; ``drive``: a callable ``t_s → q̇`` that latches the
    command the arm's drive holds from ``t_s`` (:meth:`evservo.loop.servo.Servo.latch`); ``chunk_s``: how
    far physics runs per step (the command period when it is a whole number of loop steps, else one
    loop step)."""

    def __init__(self, world, drive, chunk_s: float) -> None:
        self._world, self._drive, self.chunk_s = world, drive, chunk_s
        self._substeps = max(1, math.ceil(chunk_s / MAX_PHYSICS_DT_S - 1e-9))
        self._t_behind = self._t_ahead = 0.0
        self._q_behind = self._q_ahead = world.joint_positions()

    @staticmethod
    def physics_dt_s(chunk_s: float) -> float:
        """pybullet's fixed step (s) for chunks of ``chunk_s``: the chunk cut into equal steps no longer
        than :data:`MAX_PHYSICS_DT_S`."""
        return chunk_s / max(1, math.ceil(chunk_s / MAX_PHYSICS_DT_S - 1e-9))

    def advance_to(self, t_s: float) -> np.ndarray:
        """Step pybullet on until ``t_s`` (each chunk under the command the drive latches at its start)
        and return the joint positions (7, rad) at ``t_s`` (not before the last call's time)."""
        while self._t_ahead < t_s - 1e-9:
            qdot = self._drive(self._t_ahead)
            self._world.step(qdot, self.chunk_s)
            self._t_behind, self._q_behind = self._t_ahead, self._q_ahead
            self._t_ahead += self.chunk_s
            self._q_ahead = self._world.joint_positions()
        if self._t_ahead - self._t_behind <= 0.0:
            return self._q_ahead
        f = (t_s - self._t_behind) / (self._t_ahead - self._t_behind)
        return self._q_behind + f * (self._q_ahead - self._q_behind)
