"""Camera twist → PA10 joint velocities.

``q̇ = J⁺ (ξ + ξ_hold) + N k (q_posture − q)``, then scaled to the joint speed limits, where

- ``J`` (6, 7) is the camera-frame Jacobian from :class:`evservo.control.kinematics.ArmKinematics`
  (body twist of the camera, ``(vx, vy, vz, wx, wy, wz)`` in the camera frame, m/s and rad/s);
- ``J⁺ = Jᵀ (J Jᵀ + μ² I)⁻¹`` is the damped least-squares inverse (``μ`` = ``damping``): bounded
  joint speeds near singularities, at the price of a task error of ``μ²/(σ² + μ²)`` along a
  singular direction of singular value ``σ``;
- ``N = I − J⁺ J`` projects the posture task into the (approximate) null space of the 7-DOF arm.
  With damping it leaks ``μ² σ/(σ² + μ²)`` per unit of joint speed into the camera twist;
  negligible for a well-conditioned ``J``;
- ``ξ_hold`` (:func:`hold_correction_twist`) holds the camera height above the table and keeps
  the optical axis vertical (pointing down, world −z), computed from the current camera pose;
- the joint speed limits scale the command, never clip one joint alone (``limit_scaling``):
  ``"separate"`` (the default) splits the twist's rotation ``ξ_ω = (0, 0, 0, ωx, ωy, ωz)`` off:
  ``q̇_v = J⁺ (ξ − ξ_ω + ξ_hold) + N k (q_posture − q)`` (translation, the holds, the posture) is
  scaled by one factor to the limits first, then ``q̇_ω = J⁺ ξ_ω`` by the largest factor in [0, 1]
  that keeps ``q̇_v + b q̇_ω`` within them (:func:`headroom_fraction`): a saturated wrist slows
  the rotation only, never the translation. ``"together"`` (the old rule) scales the whole
  ``q̇`` by one factor, so the direction of the whole command is kept and a large ωz shrinks
  the translation with it. For a twist without rotation both give the same ``q̇``, bit for bit.

With a zero twist and a zero correction (camera at the desired height, axis vertical) only the
posture term is left; it vanishes at the posture target.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._kernels import dls_qdot

LIMIT_SCALINGS = ("separate", "together")
"""Choices of :attr:`ArmControllerConfig.limit_scaling` (module docstring)."""


@dataclass(frozen=True)
class ArmControllerConfig:
    """Redundancy resolution and holding terms.

    ``damping``: μ of the damped least squares (≥ 0; units of J's singular values).
    ``posture_gain_per_s``: k of the null-space posture task (≥ 0). ``posture_q_rad``: its
    target (7 joint angles, rad) or ``None`` for the kinematics' ``home_q``.
    ``height_gain_per_s`` / ``axis_gain_per_s``: gains of the height and vertical-axis holds (≥ 0).
    ``desired_height_m``: camera height above the table to hold (m, > 0), or ``None`` for no
    height hold unless one is passed to :func:`camera_twist_to_qdot`.
    ``speed_limit_scale``: fraction of the URDF joint velocity limits allowed, in (0, 1].
    ``limit_scaling``: how the command meets the joint speed limits, one of :data:`LIMIT_SCALINGS`
    — ``"separate"`` (translation first, rotation in the headroom left) or ``"together"`` (the
    whole q̇ by one factor; the old rule) (module docstring).
    """

    damping: float = 0.02
    posture_gain_per_s: float = 0.5
    posture_q_rad: tuple[float, ...] | None = None
    height_gain_per_s: float = 2.0
    axis_gain_per_s: float = 2.0
    desired_height_m: float | None = None
    speed_limit_scale: float = 1.0
    limit_scaling: str = "separate"

    def __post_init__(self) -> None:
        for name in ("damping", "posture_gain_per_s", "height_gain_per_s", "axis_gain_per_s"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"ArmControllerConfig.{name} must be >= 0, got {getattr(self, name)!r}")
        if self.posture_q_rad is not None and len(self.posture_q_rad) != 7:
            raise ValueError(
                f"ArmControllerConfig.posture_q_rad must hold 7 joint angles (rad) or be None, "
                f"got {self.posture_q_rad!r}"
            )
        if self.desired_height_m is not None and not self.desired_height_m > 0:
            raise ValueError(
                f"ArmControllerConfig.desired_height_m must be > 0 (m) or None, got {self.desired_height_m!r}"
            )
        if not 0 < self.speed_limit_scale <= 1:
            raise ValueError(f"ArmControllerConfig.speed_limit_scale must be in (0, 1], got {self.speed_limit_scale!r}")
        if self.limit_scaling not in LIMIT_SCALINGS:
            raise ValueError(
                f'ArmControllerConfig.limit_scaling must be one of {LIMIT_SCALINGS} ("separate": translation '
                f'first, rotation in the headroom; "together": one factor for all), got {self.limit_scaling!r}'
            )


def dls_pseudoinverse(J, damping: float) -> np.ndarray:
    """Damped least-squares inverse ``Jᵀ (J Jᵀ + μ² I)⁻¹`` (n, m) of ``J`` (m, n)."""
    J = np.asarray(J, dtype=float)
    if J.ndim != 2:
        raise ValueError(f"J must be a 2-D Jacobian, got shape {J.shape}")
    JJt = J @ J.T + damping**2 * np.eye(J.shape[0])
    return np.linalg.solve(JJt, J).T


def hold_correction_twist(
    T_world_camera,
    table_z: float | None,
    desired_height_m: float | None,
    height_gain_per_s: float,
    axis_gain_per_s: float,
) -> np.ndarray:
    """Camera-frame twist (6,) that holds the height and keeps the optical axis vertical.

    Height: the world-z velocity ``k_h (h_d − h)``, ``h = z_camera − table_z``, expressed in the
    camera frame (for a vertical axis it is ``vz = k_h (h − h_d)``, since z looks down). Skipped
    when ``desired_height_m`` is None. Axis: ``ω = k_a (z_c × z_d)`` with ``z_c`` the optical
    axis and ``z_d = (0, 0, −1)`` in the world, rotating ``z_c`` toward ``z_d`` (the tilt α obeys
    ``α̇ = −k_a sin α``); in the camera frame it has only ωx, ωy components.
    """
    T = np.asarray(T_world_camera, dtype=float)
    if T.shape != (4, 4):
        raise ValueError(f"T_world_camera must be a 4x4 pose, got shape {T.shape}")
    if desired_height_m is not None and table_z is None:
        raise ValueError("table_z (world z of the table top, m) is needed to hold desired_height_m; pass it")
    return _hold_twist(T, table_z, desired_height_m, height_gain_per_s, axis_gain_per_s)


def _hold_twist(T, table_z, desired_height_m, height_gain_per_s, axis_gain_per_s) -> np.ndarray:
    """:func:`hold_correction_twist` on checked inputs, in floats: ``Rᵀ v`` as numpy's 3 × 3 product of a
    transposed view sums it (from 0.0, term by term), so the result is the same to the bit."""
    twist = [0.0] * 6
    if desired_height_m is not None:
        w = height_gain_per_s * (desired_height_m - (T[2, 3] - table_z))  # world z velocity; x, y are 0.0
        for i in range(3):
            twist[i] = ((0.0 + T[0, i] * 0.0) + T[1, i] * 0.0) + T[2, i] * w
    wx, wy, wz = axis_gain_per_s * -T[1, 2], axis_gain_per_s * T[0, 2], axis_gain_per_s * 0.0  # z_c × (0, 0, −1)
    for i in range(3):
        twist[3 + i] = ((0.0 + T[0, i] * wx) + T[1, i] * wy) + T[2, i] * wz
    return np.array(twist)


def scale_to_joint_limits(qdot, qdot_max) -> np.ndarray:
    """``q̇`` scaled by one factor ≤ 1 so that ``|q̇_i| ≤ q̇max_i`` for every joint."""
    qdot = np.asarray(qdot, dtype=float)
    qdot_max = np.asarray(qdot_max, dtype=float)
    if qdot_max.shape != qdot.shape or not (qdot_max > 0).all():
        raise ValueError(f"qdot_max must be positive with shape {qdot.shape}, got {qdot_max}")
    return _scaled_to_limits(qdot, qdot_max)


def _scaled_to_limits(qdot: np.ndarray, qdot_max: np.ndarray) -> np.ndarray:
    """:func:`scale_to_joint_limits` on checked float arrays."""
    ratio = (np.abs(qdot) / qdot_max).max()
    return qdot / ratio if ratio > 1 else qdot


def headroom_fraction(qdot_base, qdot_extra, qdot_max) -> float:
    """The largest ``b`` in [0, 1] with ``|q̇_base + b q̇_extra| ≤ q̇max`` for every joint, for a
    ``q̇_base`` already within the limits (rad/s, shape (7,) each); per joint the bound is
    ``(q̇max − q̇_base)/q̇_extra`` for a positive ``q̇_extra``, ``(q̇max + q̇_base)/|q̇_extra|`` for a negative."""
    base = np.asarray(qdot_base, dtype=float)
    extra = np.asarray(qdot_extra, dtype=float)
    limits = np.asarray(qdot_max, dtype=float)
    if base.shape != extra.shape or limits.shape != base.shape or not (limits > 0).all():
        raise ValueError(f"qdot_max must be positive with shape {base.shape}, got {limits}")
    return _headroom(base, extra, limits)


def _headroom(base: np.ndarray, extra: np.ndarray, limits: np.ndarray) -> float:
    """:func:`headroom_fraction` on checked float arrays."""
    room = np.where(extra > 0, limits - base, limits + base)
    moving = extra != 0
    if not moving.any():
        return 1.0
    return float(min(1.0, max(0.0, (np.maximum(room[moving], 0.0) / np.abs(extra[moving])).min())))


def camera_twist_to_qdot(
    kin,
    q,
    twist_camera,
    cfg: ArmControllerConfig,
    frame: str = "dvs_optical",
    table_z: float | None = None,
    desired_height_m: float | None = None,
    T_world_camera: np.ndarray | None = None,
) -> np.ndarray:
    """Joint velocities (7,) rad/s realising the camera-frame twist of ``frame`` (module doc).

    ``kin`` provides ``camera_pose(q, frame)``, ``camera_jacobian(q, frame)``, ``velocity_limits``
    and ``home_q``. ``table_z``: world z of the table top (m). ``desired_height_m`` overrides
    ``cfg.desired_height_m``; with both None the height is not held (the axis still is).
    ``T_world_camera``: the camera's pose at ``q`` when the caller has it (saves a kinematics pass).
    """
    q = np.asarray(q, dtype=float)
    if q.shape != (7,):
        raise ValueError(f"q must hold the 7 PA10 joint angles (rad), got shape {q.shape}")
    twist = np.asarray(twist_camera, dtype=float)
    if twist.shape != (6,) or not np.isfinite(twist).all():
        raise ValueError(f"twist_camera must be a finite 6-vector (vx, vy, vz, wx, wy, wz), got {twist}")
    height = cfg.desired_height_m if desired_height_m is None else desired_height_m
    if height is not None and not height > 0:
        raise ValueError(f"desired_height_m must be > 0 (m), got {height!r}")
    T = kin.camera_pose(q, frame=frame) if T_world_camera is None else np.asarray(T_world_camera, dtype=float)
    if T.shape != (4, 4):
        raise ValueError(f"T_world_camera must be a 4x4 pose, got shape {T.shape}")
    if height is not None and table_z is None:
        raise ValueError("table_z (world z of the table top, m) is needed to hold desired_height_m; pass it")
    q_posture = np.asarray(kin.home_q if cfg.posture_q_rad is None else cfg.posture_q_rad, dtype=float)
    limits = cfg.speed_limit_scale * np.asarray(kin.velocity_limits, dtype=float)
    return twist_to_qdot_checked(kin, q, twist, cfg, frame, table_z, height, T, q_posture, limits)


def twist_to_qdot_checked(kin, q, twist, cfg, frame, table_z, height, T, q_posture, limits) -> np.ndarray:
    """:func:`camera_twist_to_qdot` on inputs the caller has checked: ``q`` (7,) and ``twist`` (6,)
    finite float arrays, ``height`` the height to hold (None: none) with ``table_z`` given then, ``T``
    the camera's 4×4 pose at ``q``, ``q_posture`` (7,) the posture target as an array and ``limits``
    (7,) the scaled joint speed limits (rad/s). The closed loop calls it every step with the arrays
    kept per config."""
    hold = _hold_twist(T, table_z, height, cfg.height_gain_per_s, cfg.axis_gain_per_s)
    rotation = twist[3:]
    twist = twist + hold
    J = np.ascontiguousarray(kin.camera_jacobian(q, frame=frame), dtype=float)
    posture = cfg.posture_gain_per_s * (q_posture - q) if cfg.posture_gain_per_s > 0 else np.zeros(J.shape[1])
    if cfg.limit_scaling == "together" or not rotation.any():
        qdot = dls_qdot(J, twist, float(cfg.damping), posture)  # J⁺ (ξ + ξ_hold) + (I − J⁺ J) k (q_p − q)
        return _scaled_to_limits(qdot, limits)
    xi_w = np.concatenate((np.zeros(3), rotation))
    qdot_v = _scaled_to_limits(dls_qdot(J, twist - xi_w, float(cfg.damping), posture), limits)
    qdot_w = dls_qdot(J, xi_w, float(cfg.damping), np.zeros(J.shape[1]))
    return qdot_v + _headroom(qdot_v, qdot_w, limits) * qdot_w
