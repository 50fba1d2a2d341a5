"""Sliding-window rates of the sim thread: real-time factor, step-only speed, step rate."""

from __future__ import annotations

import collections


class RateMeter:
    """Keeps (wall s, sim s, wall s spent inside steps) of the last ``window_s`` seconds.

    :meth:`rates` gives ``(rtf, capacity, steps_per_s)``: sim seconds per wall second,
    sim seconds per second spent inside ``step()`` (how fast the loop alone runs), and
    steps per second; each ``None`` until two samples span some time.
    """

    def __init__(self, window_s: float = 2.0) -> None:
        self.window_s = window_s
        self._rows: collections.deque = collections.deque()
        self._inside_s = 0.0

    def clear(self) -> None:
        self._rows.clear()

    def add(self, wall_s: float, sim_s: float, step_wall_s: float) -> None:
        self._inside_s += step_wall_s
        self._rows.append((wall_s, sim_s, self._inside_s))
        while len(self._rows) > 2 and wall_s - self._rows[0][0] > self.window_s:
            self._rows.popleft()

    def rates(self) -> tuple[float | None, float | None, float | None]:
        if len(self._rows) < 2:
            return None, None, None
        (w0, s0, c0), (w1, s1, c1) = self._rows[0], self._rows[-1]
        if w1 <= w0:
            return None, None, None
        capacity = (s1 - s0) / (c1 - c0) if c1 > c0 else None
        return (s1 - s0) / (w1 - w0), capacity, (len(self._rows) - 1) / (w1 - w0)
