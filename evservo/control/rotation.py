"""Command what the features observe: which twist components IBVS commands, for every source alike.

The rule (``LoopSettings.rotation_rule``), one of :data:`ROTATION_RULES`:

- ``"gated"`` (the default): ωz with (vx, vy) — the paper's planar law — only while the features'
  axis confidence (:mod:`evservo.axis`) is at least the threshold ``axis_confidence_min``;
  below it, or when the source gives none, (vx, vy) alone. A near-symmetric blob measures its
  position well and its orientation badly; a servo that commands ωz from its flipping axis
  saturates the wrist for nothing.
- ``"always"``: (vx, vy, ωz) whatever the confidence (the old behaviour: the paper's law).
- ``"never"``: (vx, vy) only.
"""

from __future__ import annotations

ROTATION_RULES = ("gated", "always", "never")
"""Choices of the rotation rule (module docstring)."""


def check_rotation_rule(rule, name: str = "rotation_rule") -> str:
    """``rule`` when it is one of :data:`ROTATION_RULES`, else a ValueError naming it and the choices."""
    if not isinstance(rule, str) or rule not in ROTATION_RULES:
        raise ValueError(
            f"{name} must be one of {ROTATION_RULES} (gated: ωz only when the features' axis is confident; "
            f"always: the paper's (vx, vy, ωz); never: (vx, vy)), got {rule!r}"
        )
    return rule


def commanded_dofs(rule: str, axis_confidence: float | None, axis_confidence_min: float) -> str:
    """The :data:`evservo.control.ibvs.DOF_COLUMNS` key the rule commands: ``"planar"`` (vx, vy, ωz)
    or ``"translation"`` (vx, vy). ``axis_confidence`` in [0, 1] or None (unknown: no rotation under
    ``"gated"``); ``axis_confidence_min`` the gate's threshold in [0, 1]."""
    if rule == "always":
        return "planar"
    if rule == "never":
        return "translation"
    check_rotation_rule(rule)
    confident = axis_confidence is not None and axis_confidence >= axis_confidence_min
    return "planar" if confident else "translation"
