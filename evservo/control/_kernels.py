"""numba kernels of the servo's small linear algebra, called once per control step: the point-feature
IBVS law on the current interaction matrix and the arm's damped least squares. The public functions
(:func:`evservo.control.ibvs.ibvs_twist`, :func:`evservo.control.arm.camera_twist_to_qdot`) check
their inputs and call these; units as there (normalised image coordinates, m, 1/s, rad/s)."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def point_ibvs_twist(s, s_d, Z, lam, columns, s_dot_target, use_target):  # pragma: no cover (jitted)
    """``v = −λ L⁺ (s − s_d) [− L⁺ ṡ_target]`` over the twist ``columns`` (the others zero), ``L`` the
    point interaction matrix at ``s`` and depth ``Z`` (one per point)."""
    n = s.size // 2
    k = columns.size
    L = np.empty((2 * n, k))
    for i in range(n):
        x, y, iz = s[2 * i], s[2 * i + 1], 1.0 / Z[i]
        rx = (-iz, 0.0, x * iz, x * y, -(1.0 + x * x), y)
        ry = (0.0, -iz, y * iz, 1.0 + y * y, -x * y, -x)
        for j in range(k):
            L[2 * i, j] = rx[columns[j]]
            L[2 * i + 1, j] = ry[columns[j]]
    L_pinv = np.linalg.pinv(L)
    rhs = -lam * (s - s_d)
    if use_target:
        rhs = rhs - s_dot_target
    v = L_pinv @ rhs
    twist = np.zeros(6)
    for j in range(k):
        twist[columns[j]] = v[j]
    return twist


@njit(cache=True, nogil=True)
def dls_qdot(J, twist, damping, posture_rate):  # pragma: no cover (jitted)
    """``J⁺ ξ + (I − J⁺ J) r`` with ``J⁺ = Jᵀ (J Jᵀ + μ² I)⁻¹`` (``posture_rate`` r in rad/s)."""
    m, n = J.shape
    JJt = J @ J.T
    for i in range(m):
        JJt[i, i] += damping * damping
    J_pinv = np.linalg.solve(JJt, J).T
    qdot = J_pinv @ twist
    return qdot + posture_rate - J_pinv @ (J @ posture_rate)
