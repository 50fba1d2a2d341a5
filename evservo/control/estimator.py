"""A constant-velocity Kalman filter for one source's feature centre, and its settings.

The state is a point moving in a plane at nearly constant velocity: position ``(x, y)`` and velocity
``(vx, vy)``, driven by white acceleration of spectral density ``q`` (the continuous white-noise
acceleration model; Bar-Shalom, Li & Kirubarajan, *Estimation with Applications to Tracking and
Navigation*, 2001, §6.2.2). Over a step ``dt`` per axis::

    F = [[1, dt], [0, 1]]        Q = q [[dt³/3, dt²/2], [dt²/2, dt]]        H = [1, 0],  R = σ²

This model composes exactly: predicting over ``a`` then ``b`` gives the same mean and covariance as
over ``a + b``, so a prediction across packets without features grows P as the model says, whatever
the packets' lengths. Position is measured with the same σ on both axes, so both axes share one 2×2
covariance ``P`` (rows and columns: position, velocity).

The filter is unit-agnostic: positions, σ and ``q`` must be in one length unit. The loop runs it on
the target's centre in the world, on the plane of its top (metres, m/s; :mod:`evservo.control.target_estimate`
says why and converts the σ of the features, which is in pixels); :class:`EstimatorConfig` holds the
user's parameters in the units they are measured in.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

ESTIMATORS = ("none", "kalman")
"""``LoopSettings.estimator``: ``none`` (the features as measured; feed-forward from the first-order
low-pass of :mod:`evservo.loop.servo`) or ``kalman`` (this filter, per source)."""


def _positive(owner: str, name: str, value, unit: str, allow_zero: bool = False) -> None:
    bound = ">= 0" if allow_zero else "> 0"
    ok = isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
    ok = ok and (value >= 0 if allow_zero else value > 0)
    if not ok:
        raise ValueError(f"{owner}.{name} must be a finite number {bound} ({unit}), got {value!r}")


@dataclass(frozen=True)
class EstimatorConfig:
    """One source's estimator.

    - ``sigma_px``: the measurement σ of the features' centre (px of that source's camera, per axis),
      the spread of the centre about the target's true image position. Defaults: measured by
      ``scripts/measure_feature_sigma.py`` (sudden start at 0.3 m/s; docs/results.md): see
      :data:`evservo.loop.settings.DEFAULT_ESTIMATOR_EVENTS` and ``DEFAULT_ESTIMATOR_FRAMES``.
    - ``accel_psd_m2_s3``: the process noise, the spectral density of the target's white acceleration
      on its plane (m²/s³, per axis). Its velocity then wanders by ``sqrt(q·t)`` m/s in ``t`` s. The
      default 0.05 m²/s³ is an assumption: the filter's bandwidth ``(q/r)^¼`` (``r = σ²·dt``, the
      measurement density) is then about 15 rad/s on the DVS at 1 kHz with σ 5 px (4.8 mm/px at the
      0.54 m depth of the robot's top), a settling of a few tenths of a second, while the sudden start's
      ramp (5 m/s² for 60 ms: a² × duration = 1.5 m²/s³) would ask for 30 times more and a velocity
      as noisy as the features.
    - ``max_bridge_s``: the longest time without measured features over which the prediction stands in
      for them (s); longer, and there are no features (a zero command, as without the estimator). The
      default 0.1 s is an assumption: three frames of the 30 fps frame camera, a hundred 1 ms packets,
      over which the prediction's position σ grows by ``sqrt(q t³ / 3)`` ≈ 4 mm (under a DVS pixel at
      the top's depth).
    """

    sigma_px: float = 5.0
    accel_psd_m2_s3: float = 0.05
    max_bridge_s: float = 0.1

    def __post_init__(self) -> None:
        owner = "EstimatorConfig"
        _positive(owner, "sigma_px", self.sigma_px, "px, the features' centre measurement σ")
        _positive(owner, "accel_psd_m2_s3", self.accel_psd_m2_s3, "m²/s³, the target's white-acceleration density")
        _positive(owner, "max_bridge_s", self.max_bridge_s, "s, the longest prediction without features", True)


INITIAL_SPEED_SIGMA = 1.0
"""The velocity σ the filter starts with (m/s in the loop's use; an assumption: above the 0.1–0.5 m/s
of every built-in scenario, so the first updates take the velocity from the measurements)."""


class ConstantVelocityKF:
    """The filter of the module docstring: ``x`` (2, 2) rows position (x, y) and velocity (vx, vy),
    ``P`` (2, 2) the covariance shared by both axes. ``accel_psd`` q (length²/s³). Starts empty: the
    first :meth:`update` places it at the measurement with velocity 0 ± ``initial_speed_sigma``."""

    def __init__(self, accel_psd: float, initial_speed_sigma: float = INITIAL_SPEED_SIGMA) -> None:
        _positive("ConstantVelocityKF", "accel_psd", accel_psd, "length²/s³")
        _positive("ConstantVelocityKF", "initial_speed_sigma", initial_speed_sigma, "length/s")
        self.q = float(accel_psd)
        self._v0 = float(initial_speed_sigma)
        self.x: np.ndarray | None = None
        self.P: np.ndarray | None = None

    @property
    def started(self) -> bool:
        return self.x is not None

    @property
    def position(self) -> np.ndarray:
        return self.x[0].copy()

    @property
    def velocity(self) -> np.ndarray:
        return self.x[1].copy()

    def reset(self) -> None:
        self.x = self.P = None

    def predict(self, dt_s: float) -> None:
        """Advance the state and covariance by ``dt_s`` (s, >= 0); nothing before the first update."""
        if not (math.isfinite(dt_s) and dt_s >= 0):
            raise ValueError(f"ConstantVelocityKF.predict: dt_s must be a finite number >= 0 (s), got {dt_s!r}")
        if self.x is None or dt_s == 0:
            return
        F = np.array([[1.0, dt_s], [0.0, 1.0]])
        Q = self.q * np.array([[dt_s**3 / 3, dt_s**2 / 2], [dt_s**2 / 2, dt_s]])
        self.x = F @ self.x
        self.P = F @ self.P @ F.T + Q

    def update(self, z, sigma: float) -> None:
        """Take the position measurement ``z`` (2,) of σ ``sigma`` per axis (same length unit)."""
        _positive("ConstantVelocityKF.update", "sigma", sigma, "the measurement's length unit")
        z = np.asarray(z, dtype=float)
        if z.shape != (2,) or not np.isfinite(z).all():
            raise ValueError(f"ConstantVelocityKF.update: z must be a finite (2,) position, got {z!r}")
        r = float(sigma) ** 2
        if self.x is None:
            self.x = np.array([z, [0.0, 0.0]])
            self.P = np.diag([r, self._v0**2])
            return
        s = self.P[0, 0] + r
        gain = self.P[:, 0] / s  # (2,): position and velocity gains
        self.x = self.x + np.outer(gain, z - self.x[0])
        joseph = np.eye(2) - np.outer(gain, [1.0, 0.0])  # Joseph form: P stays symmetric positive
        self.P = joseph @ self.P @ joseph.T + r * np.outer(gain, gain)
