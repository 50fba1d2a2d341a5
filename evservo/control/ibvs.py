"""Image-based visual servoing on four image points (the paper's equation 7).

Frames and units (see docs/conventions.md):

- Image points are *normalised* coordinates ``x = X/Z``, ``y = Y/Z`` in the camera
  frame (OpenCV: z forward, x right, y down). Pixels ↔ normalised only through
  :func:`pixels_to_normalised` / :func:`normalised_to_pixels`.
- A feature vector ``s`` stacks the points as ``(x1, y1, …, xN, yN)``; ``e = s − s_d``.
- The camera twist is ``(vx, vy, vz, wx, wy, wz)`` in the camera frame, m/s and rad/s.

The control law is ``v = −λ L̂⁺ e`` (Chaumette & Hutchinson 2006, part I, eq. 11 and
the law of section III). :class:`IBVSConfig` picks ``L̂``:

- ``"current"`` (default): ``L_s`` at the measured features, the depth ``Z``. The
  error then decays exponentially as long as ``L_s`` is exact (here: the camera moves
  parallel to the table at a known height, so ``Z`` is known).
- ``"desired"``: ``L_s*`` at ``s_d`` (constant; cheaper, the camera path is less direct).
- ``"mean"``: ``½ (L_s + L_s*)`` (Malis' choice; a compromise between the two).

:attr:`IBVSConfig.dofs` picks the twist components the law may use: ``"planar"`` (the paper's
setting) keeps the columns for ``(vx, vy, wz)``, ``"translation"`` only ``(vx, vy)``, ``"full"``
all six; the components left out are returned as zero.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._kernels import point_ibvs_twist

#: Columns of the interaction matrix kept by the planar restriction: vx, vy, wz.
PLANAR_COLUMNS = (0, 1, 5)

DOF_COLUMNS = {"full": (0, 1, 2, 3, 4, 5), "planar": PLANAR_COLUMNS, "translation": (0, 1)}
"""The twist components (columns of L) each choice of :attr:`IBVSConfig.dofs` commands."""

INTERACTION_CHOICES = ("current", "desired", "mean")


def _intrinsics(K) -> tuple[float, float, float, float]:
    K = np.asarray(K, dtype=float)
    if K.shape != (3, 3):
        raise ValueError(f"K must be a 3x3 intrinsic matrix, got shape {K.shape}")
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    if not (fx > 0 and fy > 0):
        raise ValueError(f"K must have positive focal lengths fx, fy (px), got fx={fx}, fy={fy}")
    if K[0, 1] != 0:
        raise ValueError(f"K must have zero skew K[0,1], got {K[0, 1]}")
    return fx, fy, cx, cy


def _points(name: str, a) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    if a.ndim != 2 or a.shape[1] != 2:
        raise ValueError(f"{name} must have shape (N, 2), got {a.shape}")
    return a


def pixels_to_normalised(uv, K) -> np.ndarray:
    """Pixel coordinates ``uv`` (N, 2) (column, row; origin at the top-left pixel's centre)
    to normalised camera coordinates ``xy`` (N, 2): ``x = (u − cx)/fx``, ``y = (v − cy)/fy``.
    No lens distortion (the simulated cameras have none)."""
    fx, fy, cx, cy = _intrinsics(K)
    uv = _points("uv", uv)
    return np.column_stack(((uv[:, 0] - cx) / fx, (uv[:, 1] - cy) / fy))


def normalised_to_pixels(xy, K) -> np.ndarray:
    """Inverse of :func:`pixels_to_normalised`: ``u = fx·x + cx``, ``v = fy·y + cy``."""
    fx, fy, cx, cy = _intrinsics(K)
    xy = _points("xy", xy)
    return np.column_stack((fx * xy[:, 0] + cx, fy * xy[:, 1] + cy))


def interaction_matrix(xy, Z) -> np.ndarray:
    """Point interaction matrix ``L`` (2N, 6) such that ``ṡ = L v`` for a static point.

    ``xy`` (N, 2) normalised coordinates, ``Z`` depth in m (scalar or (N,), > 0),
    ``v = (vx, vy, vz, wx, wy, wz)`` the camera twist in the camera frame. Rows per point:
    ``[−1/Z, 0, x/Z, xy, −(1+x²), y]`` and ``[0, −1/Z, y/Z, 1+y², −xy, −x]``.
    """
    xy = _points("xy", xy)
    n = xy.shape[0]
    Z = np.broadcast_to(np.asarray(Z, dtype=float), (n,)) if np.ndim(Z) == 0 else np.asarray(Z, dtype=float)
    if Z.shape != (n,):
        raise ValueError(f"Z must be a scalar or have shape ({n},) (one depth per point), got {Z.shape}")
    if not np.all(Z > 0):
        raise ValueError(f"Z (depth, m) must be > 0 for every point, got min {Z.min()}")
    x, y = xy[:, 0], xy[:, 1]
    inv_z = 1.0 / Z
    L = np.zeros((2 * n, 6))
    L[0::2, 0] = -inv_z
    L[0::2, 2] = x * inv_z
    L[0::2, 3] = x * y
    L[0::2, 4] = -(1.0 + x * x)
    L[0::2, 5] = y
    L[1::2, 1] = -inv_z
    L[1::2, 2] = y * inv_z
    L[1::2, 3] = 1.0 + y * y
    L[1::2, 4] = -x * y
    L[1::2, 5] = -x
    return L


def planar_interaction(L) -> np.ndarray:
    """Keep the columns of ``L`` (2N, 6) for ``(vx, vy, wz)`` → (2N, 3)."""
    L = np.asarray(L, dtype=float)
    if L.ndim != 2 or L.shape[1] != 6:
        raise ValueError(f"L must have shape (2N, 6), got {L.shape}")
    return L[:, PLANAR_COLUMNS]


def planar_to_twist(v_planar) -> np.ndarray:
    """Expand ``(vx, vy, wz)`` to the 6-vector ``(vx, vy, 0, 0, 0, wz)``."""
    v_planar = np.asarray(v_planar, dtype=float)
    if v_planar.shape != (3,):
        raise ValueError(f"v_planar must have shape (3,) = (vx, vy, wz), got {v_planar.shape}")
    twist = np.zeros(6)
    twist[list(PLANAR_COLUMNS)] = v_planar
    return twist


@dataclass(frozen=True)
class IBVSConfig:
    """The IBVS law ``v = −λ L̂⁺ e``.

    ``lambda_per_s``: gain λ (1/s), > 0. ``dofs``: the twist components commanded, a key of
    :data:`DOF_COLUMNS` (``"planar"``: (vx, vy, wz), the paper's; ``"translation"``: (vx, vy)).
    ``interaction``: which ``L̂`` — ``"current"``, ``"desired"`` or ``"mean"`` (module doc).
    ``max_linear_speed_m_s`` / ``max_angular_speed_rad_s``: optional caps (None: none; the loop
    uses none and leaves the bounds to the arm's joint speed limits): the whole twist is scaled down
    by one factor so that ‖(vx,vy,vz)‖ and ‖(wx,wy,wz)‖ stay within them (direction kept).
    """

    lambda_per_s: float = 1.0
    dofs: str = "planar"
    interaction: str = "current"
    max_linear_speed_m_s: float | None = None
    max_angular_speed_rad_s: float | None = None

    def __post_init__(self) -> None:
        if not self.lambda_per_s > 0:
            raise ValueError(f"IBVSConfig.lambda_per_s (λ) must be > 0, got {self.lambda_per_s!r}")
        if self.dofs not in DOF_COLUMNS:
            raise ValueError(f"IBVSConfig.dofs must be one of {tuple(DOF_COLUMNS)}, got {self.dofs!r}")
        if self.interaction not in INTERACTION_CHOICES:
            raise ValueError(f"IBVSConfig.interaction must be one of {INTERACTION_CHOICES}, got {self.interaction!r}")
        for name in ("max_linear_speed_m_s", "max_angular_speed_rad_s"):
            value = getattr(self, name)
            if value is not None and not value > 0:
                raise ValueError(f"IBVSConfig.{name} must be > 0 or None (no cap), got {value!r}")


def _features(name: str, s) -> np.ndarray:
    s = np.asarray(s, dtype=float)
    if s.ndim != 1 or s.size < 2 or s.size % 2:
        raise ValueError(f"{name} must be a stacked vector (x1, y1, …, xN, yN) of even length, got shape {s.shape}")
    if not np.isfinite(s).all():
        raise ValueError(f"{name} must be finite, got {s}")
    return s


def limit_twist(twist, max_linear_speed_m_s: float | None, max_angular_speed_rad_s: float | None) -> np.ndarray:
    """Scale the whole 6-vector by one factor ≤ 1 so that both speed limits hold (None: no limit)."""
    twist = np.asarray(twist, dtype=float)
    if max_linear_speed_m_s is None and max_angular_speed_rad_s is None:  # the loop's case: no norms needed
        return twist.copy()  # what twist * 1.0 gave, exactly
    v, w = np.linalg.norm(twist[:3]), np.linalg.norm(twist[3:])
    lin = np.inf if max_linear_speed_m_s is None or v == 0 else max_linear_speed_m_s / v
    ang = np.inf if max_angular_speed_rad_s is None or w == 0 else max_angular_speed_rad_s / w
    return twist * min(1.0, lin, ang)


def ibvs_twist(s, s_d, Z, cfg: IBVSConfig, s_dot_target=None, Z_desired=None) -> np.ndarray:
    """Camera twist (6,) in the camera frame that drives ``s`` to ``s_d`` exponentially.

    ``s``, ``s_d``: stacked normalised features (2N,); ``s is None`` (no features) gives the
    zero twist. ``Z``: depth of the points in m (scalar or (N,)); ``Z_desired``: depth at
    ``s_d`` (defaults to ``Z``; used only by the "desired"/"mean" choices).

    ``s_dot_target`` (2N,, 1/s): the features' image velocity due to the target's own motion
    (camera still). With it, ``ė = L v + ṡ_target``, and ``ė = −λ e`` gives the feed-forward
    law ``v = −λ L̂⁺ e − L̂⁺ ṡ_target``. The result is then scaled to the speed limits.
    """
    if s is None:
        return np.zeros(6)
    s = _features("s", s)
    s_d = _features("s_d", s_d)
    if s_d.shape != s.shape:
        raise ValueError(f"s_d must have the shape of s {s.shape}, got {s_d.shape}")
    Z_desired = Z if Z_desired is None else Z_desired
    columns = DOF_COLUMNS[cfg.dofs]
    if cfg.interaction == "current":  # the loop's law, in one compiled kernel
        Z_arr = np.asarray(Z, dtype=float)
        if Z_arr.ndim != 0 and Z_arr.shape != (s.size // 2,):
            raise ValueError(
                f"Z must be a scalar or have shape ({s.size // 2},) (one depth per point), got {Z_arr.shape}"
            )
        # np.full, not np.broadcast_to(...).copy(): that cost more than the kernel itself
        Z_points = np.full(s.size // 2, Z_arr) if Z_arr.ndim == 0 else Z_arr.copy()
        if not (Z_points > 0).all():
            raise ValueError(f"Z (depth, m) must be > 0 for every point, got min {Z_points.min()}")
        target = np.zeros(s.size) if s_dot_target is None else _features("s_dot_target", s_dot_target)
        if target.shape != s.shape:
            raise ValueError(f"s_dot_target must have the shape of s {s.shape}, got {target.shape}")
        twist = point_ibvs_twist(
            s,
            s_d,
            Z_points,
            float(cfg.lambda_per_s),
            np.array(columns, dtype=np.int64),
            target,
            s_dot_target is not None,
        )
        return limit_twist(twist, cfg.max_linear_speed_m_s, cfg.max_angular_speed_rad_s)
    if cfg.interaction == "desired":
        L = interaction_matrix(s_d.reshape(-1, 2), Z_desired)
    else:
        L = 0.5 * (interaction_matrix(s.reshape(-1, 2), Z) + interaction_matrix(s_d.reshape(-1, 2), Z_desired))
    columns = list(columns)
    L_pinv = np.linalg.pinv(L[:, columns])
    v = -cfg.lambda_per_s * (L_pinv @ (s - s_d))
    if s_dot_target is not None:
        s_dot_target = _features("s_dot_target", s_dot_target)
        if s_dot_target.shape != s.shape:
            raise ValueError(f"s_dot_target must have the shape of s {s.shape}, got {s_dot_target.shape}")
        v = v - L_pinv @ s_dot_target
    twist = np.zeros(6)
    twist[columns] = v
    return limit_twist(twist, cfg.max_linear_speed_m_s, cfg.max_angular_speed_rad_s)
