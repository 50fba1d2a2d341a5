"""How well a set of image features measures an orientation: the axis confidence, in [0, 1].

Every feature source of the loop takes its orientation from the major axis of a cloud of image
points — the event tracker and the frame camera from the eigenvectors of their cluster's or blob's
second-moment matrix ``A`` (px²), the AVF from the line through its two group medians, whose
points' second moments about their midpoint M are ``A = ¼ d dᵀ + ½ (C₁ + C₂)`` (``d = P1 − P2``,
``C_g`` a group's covariance; the moments of an equal-weight mixture of the two groups). The
confidence is the elongation of ``A`` along the axis ``u`` the features use::

    c = 1 − (u⊥ᵀ A u⊥) / (uᵀ A u),  clipped to [0, 1]

which for ``u`` the major eigenvector is ``1 − λ_min/λ_max``: 0 for an isotropic cloud (a disc, a
square: no orientation), 1 for a line, ``1 − (W/L)²`` for a uniform L × W rectangle (the robot's
0.18 × 0.12 m top: 0.56). When ``u`` is not the major axis (the AVF's two groups spread along lines
longer than their separation) ``c`` is 0.

Why the elongation is what matters (first-order perturbation of a symmetric 2 × 2 matrix): a change
``δA`` of the moments turns the major axis by ``Δθ ≈ (u⊥ᵀ δA u) / (λ_max − λ_min)``. Written with the
relative shear ``ε = |u⊥ᵀ δA u| / λ_max`` this is ``|Δθ| ≈ ε / c``: the axis error grows as 1/c, and
an error below ``θ_max`` needs ``c ≥ ε / θ_max``. :data:`AXIS_CONFIDENCE_MIN` is that bound for
``ε = 0.1`` and ``θ_max = 0.2 rad`` (11.5°): **both are assumptions**, not measurements — ε says the
events of a moving target reproduce its moments to about 10 % of the major one, θ_max is the axis
error at which commanding ωz stops paying. The frame camera's full-top blob has c = 0.56 (above
it). Measured in cruise (sudden start, events mode, seed 0): the tracker on the textured top at
λ = 8 /s, c median 0.26 (10–90 %: 0.12–0.38), above 0.5 in 1.2 % of steps; the AVF on the two-tone
top at λ = 2 /s, median 0.42 (0.36–0.55), above 0.5 in 9 %. In the same tracker run the spread of
the orientation (camera yaw within 2.9°) did *not* fall with c (47° at c 0.2–0.35, 72° at 0.35–0.5):
for event clouds the shear is not small — their shape follows the motion, not only the object — so
ε = 0.1 is not borne out there, and the gate works on them because their c stays low.
``--axis-confidence-min`` changes the threshold.
"""

from __future__ import annotations

import math

import numpy as np

AXIS_CONFIDENCE_MIN = 0.5
"""The default threshold on the axis confidence (dimensionless, [0, 1]): ``ε / θ_max`` with the
assumed ε = 0.1 (relative shear of the moments) and θ_max = 0.2 rad (module docstring)."""


def elongation(cxx: float, cxy: float, cyy: float) -> float:
    """``1 − λ_min/λ_max`` of the second-moment matrix ``[[cxx, cxy], [cxy, cyy]]`` (px², any unit),
    in [0, 1]; 0 for a zero or non-finite matrix (no points: no orientation)."""
    half_trace = 0.5 * (cxx + cyy)
    radius = math.hypot(0.5 * (cxx - cyy), cxy)
    lam_max, lam_min = half_trace + radius, half_trace - radius
    if not (math.isfinite(lam_max) and lam_max > 0.0):
        return 0.0
    return min(1.0, max(0.0, 1.0 - max(lam_min, 0.0) / lam_max))


def axis_confidence(moments, axis) -> float:
    """``1 − (u⊥ᵀ A u⊥)/(uᵀ A u)`` clipped to [0, 1] for the moments ``A`` (2, 2) and the axis
    direction ``axis`` (2,) (any length > 0); 0 when either is degenerate (module docstring)."""
    A = np.asarray(moments, dtype=float)
    u = np.asarray(axis, dtype=float)
    if A.shape != (2, 2) or u.shape != (2,):
        raise ValueError(
            f"axis_confidence needs moments of shape (2, 2) and an axis of shape (2,), got {A.shape}, {u.shape}"
        )
    return axis_confidence_of(float(A[0, 0]), float(A[0, 1]), float(A[1, 0]), float(A[1, 1]), float(u[0]), float(u[1]))


def axis_confidence_of(a00: float, a01: float, a10: float, a11: float, ux: float, uy: float) -> float:
    """:func:`axis_confidence` of ``A = [[a00, a01], [a10, a11]]`` (px²) and the axis ``(ux, uy)``, in
    Python floats: the pipeline calls it on every packet with an AVF, where the 2 × 2 numpy products
    cost ten times the arithmetic."""
    norm = math.hypot(ux, uy)
    if not (math.isfinite(norm) and norm > 0.0) or not all(map(math.isfinite, (a00, a01, a10, a11))):
        return 0.0
    ux, uy = ux / norm, uy / norm
    wx, wy = -uy, ux
    along = (ux * a00 + uy * a10) * ux + (ux * a01 + uy * a11) * uy
    across = (wx * a00 + wy * a10) * wx + (wx * a01 + wy * a11) * wy
    if not along > 0.0:
        return 0.0
    return min(1.0, max(0.0, 1.0 - max(across, 0.0) / along))


def check_axis_confidence_min(value, name: str = "axis_confidence_min") -> float:
    """``value`` as a float when it is a number in [0, 1], else a ValueError naming it and the range."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0.0 <= value <= 1.0:
        raise ValueError(
            f"{name} must be a number in [0, 1] (the axis confidence 1 − λ_min/λ_max at and above which "
            f"rotation is commanded), got {value!r}"
        )
    return float(value)
