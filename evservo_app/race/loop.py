"""Race mode: two arms over the same robot path at once, stepped in lockstep, and who answered first.

A :class:`RaceLoop` holds two :class:`evservo.loop.ClosedLoop` instances of the same scenario, each
with its own world, cameras and pipeline; one call of :meth:`RaceLoop.step` steps both by one packet,
in the runner's thread, so they share the robot's path and its sudden start to the step. Each arm
takes the app's settings with its own ``mode`` and ``source`` (:class:`RaceSide`); gains, pipeline
and tracker parameters are the shared ones.

The runner sees a :class:`RaceLoop` as one loop: its :attr:`~RaceLoop.snapshot` is arm A's (so the status line
and the usual panels keep working), and :attr:`~RaceLoop.race` is a :class:`RaceState` with arm B's snapshot and
display window, the error curves and the verdict. The verdict is the time from the robot's motion
onset to each arm's first command *toward the target* (the headless runs' ``first_toward_command_s``,
:mod:`evservo.runs.latency`: the commanded camera velocity's component along the target's direction of
motion reaching :data:`evservo.runs.latency.TOWARD_COMMAND_M_S`; a first command the wrong way is not a
response), computed on every step, not on what the GUI happens to sample.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np

from evservo.runs.latency import TOWARD_COMMAND_M_S, motion_direction

from ..logic.text import md_text
from ..logic.view import DisplayWindow

if TYPE_CHECKING:
    from evservo.control.desired import DesiredFeatures
    from evservo.loop import ClosedLoop, LoopSettings, Scenario, Snapshot
    from evservo.pipeline import PipelineResult

CURVE_PERIOD_S = 0.005
"""The error curves keep one sample per 5 ms of sim time (the plot is a few hundred pixels wide)."""


@dataclass(frozen=True)
class RaceSide:
    """One arm of a race: ``label`` shown in the GUI, ``mode`` and ``source`` of its LoopSettings."""

    label: str
    mode: str
    source: str = "avf"


TRACKER = RaceSide("event tracker", "events", "tracker")
AVF = RaceSide("AVF (paper)", "events", "avf")
FRAMES = RaceSide("frame camera", "classical", "avf")

RACE_PAIRS: dict[str, tuple[RaceSide, RaceSide]] = {
    "event tracker vs frame camera": (TRACKER, FRAMES),
    "AVF vs frame camera": (AVF, FRAMES),
    "AVF vs event tracker": (AVF, TRACKER),
}
"""The races the app offers, by name; A first."""

ARM_RGB = {"A": (255, 176, 0), "B": (0, 200, 255)}
"""Colours telling the arms apart (amber A, cyan B), in images, plot and 3D labels."""


def side_settings(settings: LoopSettings, side: RaceSide, robot_top: str) -> LoopSettings:
    """The app's settings as arm ``side`` runs them on ``robot_top``: its mode and source. An arm on the
    settings' own source runs their λ (the user's); an arm on another source runs that source's own gain
    (:meth:`evservo.loop.LoopSettings.with_source`), as a run that names a source and no λ does."""
    if side.source == settings.source:
        return replace(settings, mode=side.mode)
    return replace(settings.with_source(side.source, robot_top), mode=side.mode)


def first_command_s(
    time_s: Sequence[float] | np.ndarray,
    command_xy_m_s: Sequence[Sequence[float]] | np.ndarray,
    direction_xy: np.ndarray | None,
    onset_s: float | None,
) -> float | None:
    """Seconds from ``onset_s`` to the first sample (at or after it) whose commanded camera velocity
    (world x, y, m/s) has a component of :data:`TOWARD_COMMAND_M_S` along the target's direction of
    motion ``direction_xy`` (unit, world); None: not yet, no onset or no direction. The headless runs'
    rule (:func:`evservo.runs.latency.first_toward_command_s`)."""
    if onset_s is None or direction_xy is None:
        return None
    t = np.asarray(time_s, dtype=float)
    along = np.asarray(command_xy_m_s, dtype=float).reshape(-1, 2) @ np.asarray(direction_xy, dtype=float)
    hit = np.flatnonzero((t >= onset_s - 1e-9) & (along >= TOWARD_COMMAND_M_S))
    return float(t[hit[0]] - onset_s) if hit.size else None


def target_direction(scenario: Scenario, speed_scale: float, onset_s: float | None) -> np.ndarray | None:
    """The tracked robot's direction of motion (unit (2,), world) at its start, read from its path as the
    headless runs read it from the trace (:func:`evservo.runs.latency.motion_direction`), sampled every
    1 ms over the first second after ``onset_s`` (sim time; path time runs ``speed_scale`` × faster)."""
    if onset_s is None:
        return None
    t = onset_s + np.arange(0.0, 1.0, 1e-3)
    path = scenario.target
    xy = np.array([(st.x_m, st.y_m) for st in (path.state_at(x * speed_scale) for x in t)])
    return motion_direction(t, xy, onset_s)


def held_text(labels: tuple[str, str], held: tuple[tuple[float | None, bool], tuple[float | None, bool]]) -> str:
    """Who held the target since the start: each arm's largest image error (px) and whether it lost it.

    ``held``: per arm (largest error since the onset or None, lost at any step since the onset)."""
    parts = []
    for arm, label, (largest, lost) in zip("AB", labels, held):
        size = "–" if largest is None else f"{largest:.0f} px"
        parts.append(f"{arm} ({md_text(label)}) {'**lost it**' if lost else 'held'}, largest error {size}")
    return "; ".join(parts)


def verdict(
    labels: tuple[str, str],
    first_s: tuple[float | None, float | None],
    since_onset_s: float | None,
    held: tuple[tuple[float | None, bool], tuple[float | None, bool]] | None = None,
) -> str:
    """Which arm responded first (time to its first command toward the target) and by how much, then (with ``held``,
    once the robot has started) who held the target: responding first is not holding.

    ``first_s``: each arm's time from the onset to its first command (None: not yet);
    ``since_onset_s``: sim time since the onset now (None: the robot has not started);
    ``held``: as :func:`held_text` takes it."""
    first = _first_text(labels, first_s, since_onset_s)
    if held is None or since_onset_s is None or since_onset_s < 0:
        return first
    return f"{first}  \n{held_text(labels, held)}"


def _first_text(
    labels: tuple[str, str], first_s: tuple[float | None, float | None], since_onset_s: float | None
) -> str:
    (la, lb), (fa, fb) = (md_text(label) for label in labels), first_s
    if since_onset_s is None or since_onset_s < 0:
        return "Race: waiting for the robot's sudden start"
    if fa is None and fb is None:
        return f"Race: neither arm has commanded toward the target yet ({since_onset_s * 1e3:.0f} ms after the start)"
    if fa is not None and fb is not None:
        if abs(fa - fb) < 1e-9:
            return f"**A tie**: both arms commanded toward the target {fa * 1e3:.0f} ms after the start"
        (w, lw, tw), (loser, ll, tl) = sorted((("A", la, fa), ("B", lb, fb)), key=lambda r: r[2])
        return (
            f"**{w} ({lw}) responded first**, {(tl - tw) * 1e3:.0f} ms sooner: first command toward the target "
            f"{tw * 1e3:.0f} ms after the start, {loser} ({ll}) {tl * 1e3:.0f} ms"
        )
    w, lw, tw, loser, ll = ("A", la, fa, "B", lb) if fa is not None else ("B", lb, fb, "A", la)
    return (
        f"**{w} ({lw}) responded first**: first command toward the target {tw * 1e3:.0f} ms after the start; "
        f"{loser} ({ll}) not yet, so at least {(since_onset_s - tw) * 1e3:.0f} ms later"
    )


class Curve:
    """Append-only (t, error A, error B) samples; readers take a length and slice (no copies while
    the sim thread appends; a reset starts new arrays, so old readers keep theirs intact)."""

    def __init__(self, capacity: int = 1024) -> None:
        self.data = np.full((capacity, 3), np.nan)
        self.n = 0

    def add(self, t: float, ea: float, eb: float) -> None:
        if self.n == len(self.data):
            grown = np.full((2 * len(self.data), 3), np.nan)
            grown[: self.n] = self.data
            self.data = grown  # readers still hold the old array
        self.data[self.n] = (t, ea, eb)
        self.n += 1


@dataclass(frozen=True)
class RaceState:
    """What the GUI shows of a race at one step (see the module docstring)."""

    labels: tuple[str, str]
    sides: tuple[RaceSide, RaceSide]
    b_snapshot: Snapshot
    b_window: tuple[PipelineResult, ...]
    b_settings: LoopSettings
    a_settings: LoopSettings
    onset_s: float | None
    first_s: tuple[float | None, float | None]
    since_onset_s: float | None  # sim time since the onset at this step (None: no onset)
    held: tuple[tuple[float | None, bool], tuple[float | None, bool]]  # as held_text takes it
    curve: np.ndarray  # (n, 3): t s, error A px, error B px

    @cached_property
    def verdict(self) -> str:
        """:func:`verdict` of this step, written when first read: the sim thread publishes a state every
        step, the GUI reads one 25 times a second (the text cost the race's sim thread 3 % of its time)."""
        return verdict(self.labels, self.first_s, self.since_onset_s, self.held)

    def max_errors_px(self) -> tuple[float | None, float | None]:
        """Each arm's largest image error so far (px; None before any finite sample)."""
        out = []
        for col in (1, 2):
            e = self.curve[:, col]
            e = e[np.isfinite(e)]
            out.append(float(e.max()) if e.size else None)
        return tuple(out)

    def plot_data(self, max_points: int = 400) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(t, error A, error B) for uPlot, at most about ``max_points`` samples; gaps as 0."""
        c = self.curve
        if len(c) < 2:
            return (np.array([0.0, 1.0]), np.zeros(2), np.zeros(2))
        if len(c) > max_points:
            c = c[np.unique(np.linspace(0, len(c) - 1, max_points).round().astype(int))]
        t, ea, eb = c[:, 0], c[:, 1], c[:, 2]
        return (t, np.where(np.isfinite(ea), ea, 0.0), np.where(np.isfinite(eb), eb, 0.0))


class RaceLoop:
    """Two closed loops over one scenario, stepped together (module docstring).

    ``make(scenario)`` builds one :class:`~evservo.loop.ClosedLoop`; ``settings`` are the app's."""

    def __init__(
        self,
        make: Callable[[Scenario], ClosedLoop],
        scenario: Scenario,
        sides: tuple[RaceSide, RaceSide],
        settings: LoopSettings,
        name: str = "",
    ) -> None:
        self.sides = sides
        self.name = name
        self.scenario = scenario
        self.settings = settings
        self.a = make(scenario)
        try:
            self.b = make(scenario)
        except Exception:
            self.a.close()
            raise
        for arm, side in ((self.a, sides[0]), (self.b, sides[1])):
            if side.mode == "classical":  # its panel shows the frame camera: its DVS would be work for nothing
                arm.dvs_when_idle = False
        self.dt_s = self.a.dt_s
        self.apply(settings)
        self._fresh()

    # ------------------------------------------------------------- LoopLike
    @property
    def snapshot(self) -> Snapshot:
        return self.a.snapshot

    def apply(self, settings: LoopSettings) -> None:
        """Each arm takes ``settings`` with its side's mode and source (raises before either changes)."""
        top = self.scenario.robot_top
        sa, sb = side_settings(settings, self.sides[0], top), side_settings(settings, self.sides[1], top)
        self.a.apply(sa)
        self.b.apply(sb)
        self.settings = settings

    def step(self) -> Snapshot:
        sa, sb = self.a.step(), self.b.step()
        self._b_window = self._window.add(sb.pipeline_result, self._window_us())
        self._record(sa, sb)
        return sa

    def reset(self) -> Snapshot:
        self.a.reset()
        self.b.reset()
        self._fresh()
        return self.a.snapshot

    def close(self) -> None:
        self.a.close()
        self.b.close()

    def capture_sd(self, fresh_frame: bool = False) -> dict[str, DesiredFeatures]:
        got = self.a.capture_sd(fresh_frame)
        self.b.capture_sd(fresh_frame)
        return got

    # ------------------------------------------------------------------ race
    @property
    def race(self) -> RaceState:
        t = float(self.a.snapshot.sim_time_s)
        since = None if self._onset is None else t - self._onset
        labels = (self.sides[0].label, self.sides[1].label)
        return RaceState(
            labels=labels,
            sides=self.sides,
            b_snapshot=self.b.snapshot,
            b_window=self._b_window,
            b_settings=self.b.settings,
            a_settings=self.a.settings,
            onset_s=self._onset,
            first_s=tuple(self._first),
            since_onset_s=since,
            held=tuple(zip(self._largest, self._lost)),
            curve=self._curve.data[: self._curve.n],
        )

    def _fresh(self) -> None:
        onset = self.scenario.target.motion_onset_s
        scale = float(self.settings.robot_speed_scale)
        self._onset = None if onset is None else onset / scale
        self._direction = target_direction(self.scenario, scale, self._onset)
        self._first: list[float | None] = [None, None]
        self._largest: list[float | None] = [None, None]  # each arm's largest image error since the onset (px)
        self._lost = [False, False]  # each arm lost the target at some step since the onset
        self._curve = Curve()
        self._next_sample = 0.0
        self._window = DisplayWindow()
        self._b_window: tuple[PipelineResult, ...] = ()

    def _window_us(self) -> int:
        try:
            return int(self.settings.pipeline.feature.window_us)
        except AttributeError:
            return 50_000

    def _record(self, sa: Snapshot, sb: Snapshot) -> None:
        t = float(sa.sim_time_s)
        if self._onset is not None and t >= self._onset - 1e-9:
            for i, snap in enumerate((sa, sb)):
                err = float(snap.error_px)
                if np.isfinite(err) and (self._largest[i] is None or err > self._largest[i]):
                    self._largest[i] = err
                self._lost[i] = self._lost[i] or bool(snap.lost)
                if self._first[i] is None:
                    R = snap.camera_poses[snap.active_camera][:3, :3]  # the twist is in the active camera's frame
                    world = R @ np.asarray(snap.twist_cmd[:3], dtype=float)
                    self._first[i] = first_command_s([t], [world[:2]], self._direction, self._onset)
        if t >= self._next_sample - 1e-9:
            self._curve.add(t, float(sa.error_px), float(sb.error_px))
            self._next_sample = t + CURVE_PERIOD_S
