"""Analytic event streams for tests: two-tone objects moving over a mid-grey field.

An object is a rectangle of ``length_px`` along its heading and ``width_px`` across,
its front half brighter and its back half darker than the field (the mobile robot's
top, see docs). Its centre moves along the heading at ``speed_px_s`` from
``start_px`` at ``t_start_us`` (still before). Pixel centres are at integer (x, y); a
pixel is on the object's track when its lateral offset from the track axis is below
``width_px / 2``. Each straight edge, perpendicular to the heading, passes a pixel centre
at a time known in closed form and makes the pixel emit ``events_per_edge`` events
of one polarity, the first exactly then and the others spaced by the time the edge
takes to cross one pixel (1 / speed):

- front edge (grey → bright) at along-track offset +L/2: ON;
- middle line (bright → dark) at 0: OFF;
- back edge (dark → grey) at −L/2: ON.

So a pixel crossed once, with no event before, yields exactly two transitions, an
ON→OFF one at the middle and an OFF→ON one at the back edge, each with
Δt = (L/2) / speed (up to the rounding of event times to whole µs). Nothing here
uses evservo's pipeline code.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from evservo.events import EVENT_DTYPE, SensorSize

EDGES = ((+0.5, 1), (0.0, 0), (-0.5, 1))
"""(offset along the heading in object lengths, polarity) of the front, middle and back edges."""


@dataclass(frozen=True)
class TwoToneObject:
    start_px: tuple[float, float]
    heading_rad: float
    speed_px_s: float
    length_px: float = 32.0
    width_px: float = 16.0
    t_start_us: int = 0
    events_per_edge: int = 2
    edges: tuple[int, ...] = (0, 1, 2)
    """Which edges emit events (0 front, 1 middle, 2 back); (0, 1) makes a bright-only object."""

    @property
    def direction(self) -> np.ndarray:
        return np.array([np.cos(self.heading_rad), np.sin(self.heading_rad)])

    @property
    def dt_us(self) -> float:
        """The transition time every crossed pixel shows: (L/2) / speed, in µs."""
        return 0.5 * self.length_px / self.speed_px_s * 1e6

    def along_px(self, t_us) -> np.ndarray:
        """Distance the centre has travelled along the heading at ``t_us`` (px)."""
        dt_s = np.maximum(np.asarray(t_us, dtype=np.float64) - self.t_start_us, 0.0) * 1e-6
        return self.speed_px_s * dt_s

    def centre_px(self, t_us) -> np.ndarray:
        """Image position (x, y) of the object's centre (the bright/dark line) at ``t_us``."""
        return np.asarray(self.start_px, dtype=np.float64) + np.multiply.outer(self.along_px(t_us), self.direction)

    def edge_crossings(self, sensor_size: SensorSize, t_end_us: int):
        """Per crossing: (time µs float, x, y, polarity, edge index 0 front / 1 middle / 2 back)."""
        xs, ys = np.meshgrid(np.arange(sensor_size.width), np.arange(sensor_size.height))
        rel = np.stack([xs.ravel() - self.start_px[0], ys.ravel() - self.start_px[1]], axis=1)
        u = self.direction
        along = rel @ u
        lateral = rel @ np.array([-u[1], u[0]])
        on_track = np.abs(lateral) < 0.5 * self.width_px
        out = []
        for edge_index, (offset, polarity) in enumerate(EDGES):
            if edge_index not in self.edges:
                continue
            distance = along - offset * self.length_px  # how far the edge must travel to reach the pixel
            ok = on_track & (distance >= 0)
            tau = self.t_start_us + distance[ok] / self.speed_px_s * 1e6
            keep = tau <= t_end_us
            n = int(keep.sum())
            out.append(
                (tau[keep], xs.ravel()[ok][keep], ys.ravel()[ok][keep], np.full(n, polarity), np.full(n, edge_index))
            )
        return tuple(np.concatenate(col) for col in zip(*out))

    def events(self, sensor_size: SensorSize, t_end_us: int) -> np.ndarray:
        """All events of the object up to ``t_end_us`` (unsorted; combine with :func:`stream`)."""
        tau, x, y, p, _ = self.edge_crossings(sensor_size, t_end_us)
        k = self.events_per_edge
        step_us = 1e6 / self.speed_px_s
        t = (tau[:, None] + step_us * np.arange(k)[None, :]).ravel()
        ev = np.empty(t.size, dtype=EVENT_DTYPE)
        ev["t"] = np.rint(t).astype(np.int64)
        ev["x"] = np.repeat(x, k)
        ev["y"] = np.repeat(y, k)
        ev["p"] = np.repeat(p, k)
        return ev[ev["t"] <= t_end_us]


def noise_events(
    sensor_size: SensorSize, rate_hz_per_px: float, t_start_us: int, t_end_us: int, seed: int
) -> np.ndarray:
    """Background activity: Poisson events per pixel at ``rate_hz_per_px``, random polarity (unsorted)."""
    rng = np.random.default_rng(seed)
    n_px = sensor_size.width * sensor_size.height
    n = rng.poisson(rate_hz_per_px * n_px * (t_end_us - t_start_us) * 1e-6)
    ev = np.empty(n, dtype=EVENT_DTYPE)
    ev["t"] = rng.integers(t_start_us, t_end_us + 1, n)
    ev["x"] = rng.integers(0, sensor_size.width, n)
    ev["y"] = rng.integers(0, sensor_size.height, n)
    ev["p"] = rng.integers(0, 2, n)
    return ev


def stream(*parts: np.ndarray, seed: int = 0) -> np.ndarray:
    """Join event arrays into one time-sorted stream; events at the same µs in a seeded random order.

    (A fixed order within a µs — say by row — would bias running means towards the last rows.)
    """
    ev = np.concatenate(parts) if parts else np.zeros(0, dtype=EVENT_DTYPE)
    shuffle = np.random.default_rng(seed).permutation(ev.size)
    ev = ev[shuffle]
    return ev[np.argsort(ev["t"], kind="stable")]


def expected_transitions(obj: TwoToneObject, sensor_size: SensorSize, t_end_us: int):
    """The transitions the geometry predicts for one object alone on a silent sensor.

    Returns (t µs float, x, y, dp) of every pixel's middle-line (ON→OFF, dp −1) and
    back-edge (OFF→ON, dp +1) crossing that follows an earlier crossing of the same pixel.
    """
    tau, x, y, p, edge = obj.edge_crossings(sensor_size, t_end_us)
    key = y.astype(np.int64) * sensor_size.width + x
    front = set(key[edge == 0].tolist())
    middle = set(key[edge == 1].tolist())
    want = np.array(
        [(e == 1 and k in front) or (e == 2 and k in middle) for k, e in zip(key.tolist(), edge.tolist())], dtype=bool
    )
    dp = np.where(edge == 1, -1, 1)
    return tau[want], x[want], y[want], dp[want]
