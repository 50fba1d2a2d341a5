"""The timeline's markers, found step by step from the published snapshots: the target's motion onset,
each arm's first command toward the target and each stage switch.

The rules are the headless runs' (:mod:`evservo.runs.run`, :mod:`evservo.runs.latency`), applied to each
snapshot as it is published instead of to a whole trace:

- **onset**: the tracked robot's motion onset in sim time, its path's onset divided by the speed scale in
  force when the run starts (:func:`evservo.runs.run.motion_onset_s`); a race says its own
  (:attr:`evservo_app.race.loop.RaceState.onset_s`, the same figure);
- **first command toward the target**: the first step at or after the onset whose commanded camera
  velocity (world x, y) has a component of at least :data:`evservo.runs.latency.TOWARD_COMMAND_M_S`
  (0.01 m/s) along the target's direction of motion (read over its first
  :data:`evservo.runs.latency.DIRECTION_BASE_M` of travel after the onset). In a race each arm's comes
  from the race's verdict (:attr:`~evservo_app.race.loop.RaceState.first_s`), computed by the race loop on
  every step with this rule;
- **stage switch**: a step whose stage differs from the previous step's (as the trace's ``switches``).

No viser here; :class:`~evservo_app.logic.timeline.Timeline` calls :meth:`ArmMarkers.add` per step.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from evservo.runs.latency import DIRECTION_BASE_M, TOWARD_COMMAND_M_S

ONSET, FIRST_COMMAND, STAGE_SWITCH = "onset", "first command", "stage switch"
MARKER_KINDS = (ONSET, FIRST_COMMAND, STAGE_SWITCH)
MARKER_RGB = {ONSET: (220, 30, 30), FIRST_COMMAND: (30, 150, 60), STAGE_SWITCH: (90, 90, 230)}
"""Each kind's colour in the timeline strip (red onset, green first command, blue stage switch)."""
MARKER_GLYPH = {ONSET: "▲", FIRST_COMMAND: "●", STAGE_SWITCH: "◆"}

LEGEND = (
    "**Markers** on the strip and in *Jump to marker*:  \n"
    "<span style='color:#dc1e1e'>▲ onset</span>: the target robot starts to move (the scenario's motion onset "
    "÷ the speed scale, sim time)  \n"
    "<span style='color:#1e963c'>● first command</span> (per arm): the first command toward the target, "
    f"the camera velocity's component along the target's motion ≥ {TOWARD_COMMAND_M_S:g} m/s (the headless "
    "runs' rule)  \n"
    "<span style='color:#5a5ae6'>◆ stage switch</span> (per arm): 1 detect → 2 event servo → 3 frame servo; "
    "the grey line is the cursor  \n"
    "**In the panels**: s_d, the desired features (where the four points should be); P1, P2, the medians "
    "of the tracked cluster's ON→OFF and OFF→ON transitions (px); V1, V2, the virtual points on the "
    "perpendicular through their midpoint; τ_b, the dominant transition time Δt of the histogram (ms), "
    "which stage 1 places the band [τ1, τ2] around."
)
"""What the markers are, and the panels' symbols (issue 21, item 6)."""


@dataclass(frozen=True)
class Marker:
    """One marker: ``t_s`` sim time (s), ``kind`` one of :data:`MARKER_KINDS`, ``arm`` "A"/"B" in a race
    (None: one arm, or the onset), ``label`` what the GUI lists."""

    t_s: float
    kind: str
    arm: str | None
    label: str


def _prefix(arm: str | None) -> str:
    return f"{arm}: " if arm else ""


class ArmMarkers:
    """One arm's stage switches and (with ``own_first=True``) its first command toward the target.

    ``onset_s``: the onset in sim time (None: the target never moves); ``target_robot``: the tracked
    robot's row in ``robot_poses``."""

    def __init__(self, arm: str | None, onset_s: float | None, target_robot: int = 0, own_first: bool = True) -> None:
        self.arm = arm
        self.onset_s = onset_s
        self.target_robot = int(target_robot)
        self.own_first = own_first
        self.first_t_s: float | None = None
        self._stage: int | None = None
        self._xy0: np.ndarray | None = None
        self._direction: np.ndarray | None = None
        self._pending: list[tuple[float, np.ndarray]] = []  # (t, command xy) from the onset to the direction

    def add(self, snap) -> list[Marker]:
        """The markers ``snap`` (the next step's snapshot) sets."""
        out: list[Marker] = []
        t = float(snap.sim_time_s)
        stage = getattr(snap, "stage", None)
        if stage is not None and self._stage is not None and stage != self._stage:
            out.append(Marker(t, STAGE_SWITCH, self.arm, f"{_prefix(self.arm)}stage {self._stage} → {stage}"))
        self._stage = stage
        if self.own_first and self.first_t_s is None and self.onset_s is not None and t >= self.onset_s - 1e-9:
            hit = self._toward(t, snap)
            if hit is not None:
                self.first_t_s = hit
                out.append(self.first_marker(hit))
        return out

    def first_marker(self, t_s: float) -> Marker:
        return Marker(t_s, FIRST_COMMAND, self.arm, f"{_prefix(self.arm)}first command toward the target")

    def _toward(self, t: float, snap) -> float | None:
        poses = getattr(snap, "robot_poses", None)
        twist = getattr(snap, "twist_cmd", None)
        cams = getattr(snap, "camera_poses", None) or {}
        active = getattr(snap, "active_camera", None)
        if poses is None or twist is None or active not in cams:
            return None
        xy = np.asarray(poses, dtype=float).reshape(-1, 3)[self.target_robot, :2]
        command = (np.asarray(cams[active], dtype=float)[:3, :3] @ np.asarray(twist[:3], dtype=float))[:2]
        if self._direction is None:
            if self._xy0 is None:
                self._xy0 = xy
            self._pending.append((t, command))
            d = xy - self._xy0
            if np.linalg.norm(d) < DIRECTION_BASE_M:
                return None
            self._direction = d / np.linalg.norm(d)
            pending, self._pending = self._pending, []
            for tp, cp in pending:
                if float(cp @ self._direction) >= TOWARD_COMMAND_M_S:
                    return tp
            return None
        return t if float(command @ self._direction) >= TOWARD_COMMAND_M_S else None


STRIP_SIZE = (44, 360)
"""(height, width) px of the timeline strip image."""


def render_strip(
    span: tuple[float, float] | None,
    markers: tuple[Marker, ...],
    cursor_s: float | None,
    size: tuple[int, int] = STRIP_SIZE,
) -> np.ndarray:
    """The timeline as an RGB image: the kept span (s) as a bar with its ends' times, a tick per marker in
    its kind's colour (arm A's above the bar's middle, B's below, the onset across), the cursor as a grey line."""
    h, w = size
    img = np.full((h, w, 3), 246, np.uint8)
    x0, x1, y0, y1 = 6, w - 6, 6, h - 16
    cv2.rectangle(img, (x0, y0), (x1, y1), (225, 225, 230), -1)
    if span is None:
        cv2.putText(img, "nothing kept yet", (x0, h - 4), cv2.FONT_HERSHEY_SIMPLEX, 0.38, (90, 90, 90), 1, cv2.LINE_AA)
        return img
    lo, hi = span
    scale = (x1 - x0) / max(hi - lo, 1e-9)

    def x_of(t: float) -> int:
        return int(round(x0 + (min(max(t, lo), hi) - lo) * scale))

    mid = (y0 + y1) // 2
    for m in markers:
        x = x_of(m.t_s)
        top, bottom = (y0, y1) if m.arm is None else ((y0, mid) if m.arm == "A" else (mid, y1))
        cv2.line(img, (x, top), (x, bottom), MARKER_RGB[m.kind], 3 if m.kind == ONSET else 2)
    if cursor_s is not None:
        x = x_of(cursor_s)
        cv2.line(img, (x, y0 - 4), (x, y1 + 4), (60, 60, 60), 2)
    font, grey = cv2.FONT_HERSHEY_SIMPLEX, (70, 70, 70)
    cv2.putText(img, f"{lo:.3f} s", (x0, h - 3), font, 0.38, grey, 1, cv2.LINE_AA)
    right = f"{hi:.3f} s"
    (tw, _), _ = cv2.getTextSize(right, font, 0.38, 1)
    cv2.putText(img, right, (x1 - tw, h - 3), font, 0.38, grey, 1, cv2.LINE_AA)
    return img
