"""A camera pose between two poses: translation interpolated linearly, rotation along the geodesic."""

from __future__ import annotations

import numpy as np
import pinocchio as pin


def interpolate_pose(T_a: np.ndarray, T_b: np.ndarray, f: float) -> np.ndarray:
    """The 4×4 pose a fraction ``f`` (0 → ``T_a``, 1 → ``T_b``) of the way from ``T_a`` to ``T_b``:
    ``t = (1 − f) t_a + f t_b``, ``R = R_a exp(f log(R_aᵀ R_b))``."""
    T = np.eye(4)
    R_a = T_a[:3, :3]
    T[:3, :3] = R_a @ pin.exp3(f * pin.log3(R_a.T @ T_b[:3, :3]))
    T[:3, 3] = (1.0 - f) * T_a[:3, 3] + f * T_b[:3, 3]
    return T
