"""Scripted paths of the mobile robot: wait, accelerate, cruise, turn, stop.

A path is a start pose on the table plus a sequence of segments, evaluated in closed
form (no integration error, deterministic): :meth:`RobotPath.state_at` gives the pose
``(x_m, y_m)`` in the world frame (z up, on the table top), the heading ``yaw_rad``
(0 = +x, counter-clockwise positive), the forward speed and the yaw rate at any time.

Segments (each a frozen dataclass; the robot starts at rest):

- :class:`Wait` ``duration_s`` at rest (the speed must be 0 when it starts);
- :class:`Accelerate` to ``speed_m_s`` at ``accel_m_s2`` (also decelerates), straight;
- :class:`Cruise` ``duration_s`` (or ``distance_m``) at the current speed, straight;
- :class:`Turn` by ``angle_deg`` (positive = left) on an arc of ``radius_m`` at the current
  speed; at rest (or ``radius_m = 0``) it turns in place at ``yaw_rate_deg_s``;
- :class:`Stop` at ``decel_m_s2`` down to rest.

After the last segment the robot keeps its last speed and heading (straight on).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

_AT_REST_M_S = 1e-9
"""Below this forward speed (m/s) the robot counts as at rest (turns happen in place)."""


def _require(ok: bool, owner: str, name: str, rule: str, value) -> None:
    if not ok:
        raise ValueError(f"{owner}.{name} must be {rule}, got {value!r}")


def _finite(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


@dataclass(frozen=True)
class Wait:
    """Stay at rest for ``duration_s`` seconds."""

    duration_s: float

    def __post_init__(self) -> None:
        _require(_finite(self.duration_s) and self.duration_s >= 0, "Wait", "duration_s", ">= 0 (s)", self.duration_s)


@dataclass(frozen=True)
class Accelerate:
    """Change the forward speed linearly to ``speed_m_s`` at ``accel_m_s2`` (m/s²), heading fixed."""

    speed_m_s: float
    accel_m_s2: float

    def __post_init__(self) -> None:
        _require(
            _finite(self.speed_m_s) and self.speed_m_s >= 0, "Accelerate", "speed_m_s", ">= 0 (m/s)", self.speed_m_s
        )
        _require(
            _finite(self.accel_m_s2) and self.accel_m_s2 > 0, "Accelerate", "accel_m_s2", "> 0 (m/s²)", self.accel_m_s2
        )


@dataclass(frozen=True)
class Cruise:
    """Keep the current speed and heading for ``duration_s`` seconds or over ``distance_m`` metres
    (exactly one of the two; a distance keeps the path's geometry when its speed is scaled)."""

    duration_s: float | None = None
    distance_m: float | None = None

    def __post_init__(self) -> None:
        if (self.duration_s is None) == (self.distance_m is None):
            raise ValueError(
                f"Cruise needs exactly one of duration_s or distance_m, got duration_s={self.duration_s!r}, "
                f"distance_m={self.distance_m!r}"
            )
        if self.duration_s is not None:
            _require(
                _finite(self.duration_s) and self.duration_s >= 0, "Cruise", "duration_s", ">= 0 (s)", self.duration_s
            )
        else:
            _require(
                _finite(self.distance_m) and self.distance_m >= 0, "Cruise", "distance_m", ">= 0 (m)", self.distance_m
            )


@dataclass(frozen=True)
class Turn:
    """Turn by ``angle_deg`` (positive = counter-clockwise, seen from above).

    Moving: on an arc of ``radius_m`` at the current speed (yaw rate = speed / radius).
    At rest or with ``radius_m == 0``: in place at ``yaw_rate_deg_s``.
    """

    angle_deg: float
    radius_m: float = 0.0
    yaw_rate_deg_s: float = 90.0

    def __post_init__(self) -> None:
        _require(
            _finite(self.angle_deg) and self.angle_deg != 0,
            "Turn",
            "angle_deg",
            "a non-zero number (deg)",
            self.angle_deg,
        )
        _require(_finite(self.radius_m) and self.radius_m >= 0, "Turn", "radius_m", ">= 0 (m)", self.radius_m)
        _require(
            _finite(self.yaw_rate_deg_s) and self.yaw_rate_deg_s > 0,
            "Turn",
            "yaw_rate_deg_s",
            "> 0 (deg/s)",
            self.yaw_rate_deg_s,
        )


@dataclass(frozen=True)
class Stop:
    """Decelerate at ``decel_m_s2`` (m/s²) to rest, heading fixed."""

    decel_m_s2: float

    def __post_init__(self) -> None:
        _require(_finite(self.decel_m_s2) and self.decel_m_s2 > 0, "Stop", "decel_m_s2", "> 0 (m/s²)", self.decel_m_s2)


Segment = Wait | Accelerate | Cruise | Turn | Stop
SEGMENT_KINDS = {"wait": Wait, "accelerate": Accelerate, "cruise": Cruise, "turn": Turn, "stop": Stop}


@dataclass(frozen=True)
class RobotState:
    """The robot at one instant: world position (m), heading (rad), forward speed (m/s), yaw rate (rad/s)."""

    x_m: float
    y_m: float
    yaw_rad: float
    speed_m_s: float
    yaw_rate_rad_s: float


@dataclass(frozen=True)
class _Piece:
    """One segment resolved in time: start time, duration, start state, acceleration, yaw rate."""

    t0_s: float
    duration_s: float
    start: RobotState
    accel_m_s2: float
    yaw_rate_rad_s: float


def _advance(s: RobotState, tau: float, accel: float, yaw_rate: float) -> RobotState:
    """Closed-form motion for ``tau`` s: straight with constant ``accel``, or an arc/turn in place
    with constant speed and ``yaw_rate`` (``accel`` and ``yaw_rate`` are never both non-zero)."""
    if yaw_rate == 0.0:
        d = s.speed_m_s * tau + 0.5 * accel * tau * tau
        return RobotState(
            s.x_m + d * math.cos(s.yaw_rad), s.y_m + d * math.sin(s.yaw_rad), s.yaw_rad, s.speed_m_s + accel * tau, 0.0
        )
    yaw = s.yaw_rad + yaw_rate * tau
    radius = s.speed_m_s / yaw_rate
    x = s.x_m + radius * (math.sin(yaw) - math.sin(s.yaw_rad))
    y = s.y_m - radius * (math.cos(yaw) - math.cos(s.yaw_rad))
    return RobotState(x, y, yaw, s.speed_m_s, yaw_rate)


@dataclass(frozen=True)
class RobotPath:
    """A robot's start pose (world frame, m and deg) and its segments, in order."""

    start_x_m: float
    start_y_m: float
    start_yaw_deg: float = 0.0
    segments: tuple = ()

    def __post_init__(self) -> None:
        for name in ("start_x_m", "start_y_m", "start_yaw_deg"):
            _require(_finite(getattr(self, name)), "RobotPath", name, "a finite number", getattr(self, name))
        object.__setattr__(self, "segments", tuple(self.segments))
        for i, seg in enumerate(self.segments):
            if not isinstance(seg, tuple(SEGMENT_KINDS.values())):
                raise ValueError(f"RobotPath.segments[{i}] must be one of {sorted(SEGMENT_KINDS)}, got {seg!r}")
        object.__setattr__(self, "_pieces", self._resolve())

    def _resolve(self) -> tuple[_Piece, ...]:
        state = RobotState(self.start_x_m, self.start_y_m, math.radians(self.start_yaw_deg), 0.0, 0.0)
        t = 0.0
        pieces = []
        for i, seg in enumerate(self.segments):
            accel, yaw_rate = 0.0, 0.0
            if isinstance(seg, Wait):
                if state.speed_m_s > _AT_REST_M_S:
                    raise ValueError(
                        f"RobotPath.segments[{i}] (wait) needs the robot at rest, "
                        f"but it moves at {state.speed_m_s} m/s; "
                        "put a stop segment before it"
                    )
                duration = seg.duration_s
            elif isinstance(seg, (Accelerate, Stop)):
                target = seg.speed_m_s if isinstance(seg, Accelerate) else 0.0
                rate = seg.accel_m_s2 if isinstance(seg, Accelerate) else seg.decel_m_s2
                dv = target - state.speed_m_s
                duration = abs(dv) / rate
                accel = math.copysign(rate, dv) if dv else 0.0
            elif isinstance(seg, Cruise):
                if seg.duration_s is not None:
                    duration = seg.duration_s
                elif state.speed_m_s > _AT_REST_M_S:
                    duration = seg.distance_m / state.speed_m_s
                else:
                    raise ValueError(
                        f"RobotPath.segments[{i}] (cruise) gives distance_m = {seg.distance_m} with the robot at rest; "
                        "accelerate first or give duration_s"
                    )
            else:  # Turn
                angle = math.radians(seg.angle_deg)
                moving = state.speed_m_s > _AT_REST_M_S
                if moving and seg.radius_m > 0:
                    yaw_rate = math.copysign(state.speed_m_s / seg.radius_m, angle)
                elif moving:
                    raise ValueError(
                        f"RobotPath.segments[{i}] (turn) has radius_m = 0 "
                        f"while the robot moves at {state.speed_m_s} m/s; "
                        "give a radius_m > 0 or stop first to turn in place"
                    )
                else:
                    yaw_rate = math.copysign(math.radians(seg.yaw_rate_deg_s), angle)
                duration = angle / yaw_rate
            pieces.append(_Piece(t, duration, state, accel, yaw_rate))
            state = _advance(state, duration, accel, yaw_rate)
            if accel:  # land exactly on the target speed (no rounding drift)
                state = replace(state, speed_m_s=seg.speed_m_s if isinstance(seg, Accelerate) else 0.0)
            state = replace(state, yaw_rate_rad_s=0.0)
            t += duration
        pieces.append(_Piece(t, math.inf, state, 0.0, 0.0))
        return tuple(pieces)

    @property
    def scripted_duration_s(self) -> float:
        """Time at which the last segment ends (the robot goes straight on after it)."""
        return self._pieces[-1].t0_s

    def state_at(self, t_s: float) -> RobotState:
        """The robot's state at simulation time ``t_s`` (s); before 0 it is at its start pose."""
        t_s = max(0.0, float(t_s))
        piece = self._pieces[0]
        for p in self._pieces:
            if p.t0_s <= t_s:
                piece = p
            else:
                break
        tau = min(t_s - piece.t0_s, piece.duration_s)
        return _advance(piece.start, tau, piece.accel_m_s2, piece.yaw_rate_rad_s)

    @property
    def motion_onset_s(self) -> float | None:
        """First time the robot moves (speed or yaw rate becomes non-zero); None if it never does."""
        for p in self._pieces:
            if p.accel_m_s2 != 0.0 or p.yaw_rate_rad_s != 0.0 or p.start.speed_m_s != 0.0:
                return p.t0_s
        return None

    @property
    def max_speed_m_s(self) -> float:
        """The highest forward speed the path reaches (m/s)."""
        return max([p.start.speed_m_s for p in self._pieces] + [0.0])

    def with_speed_scale(self, scale: float) -> RobotPath:
        """The same path with every target speed multiplied by ``scale`` (> 0).

        Accelerations and turn radii are kept (the motor's limits and the geometry), so ramps
        and arcs take longer or shorter; waits and cruises keep their durations.
        """
        _require(_finite(scale) and scale > 0, "RobotPath.with_speed_scale", "scale", "> 0", scale)
        segs = tuple(
            replace(s, speed_m_s=s.speed_m_s * scale) if isinstance(s, Accelerate) else s for s in self.segments
        )
        return replace(self, segments=segs)
