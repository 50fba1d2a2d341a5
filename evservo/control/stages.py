"""The stage machine: the paper's three stages (section 3.2, figure 7) as a pure state machine.

Stages:

1. **detect** — the arm is still. When the Δt histogram of the scene's transitions has a
   dominant transition time τ_b (it is not flat), the band of interest is placed around it,
   ``[τ_b / f, τ_b · f]`` with ``f = band_factor`` (unless the user fixed the band), and a
   valid AVF computed with that band moves the machine to stage 2.
2. **AVF servo** — IBVS on the active visual features, every packet. When the AVF is lost —
   the histogram is flat, or fewer than ``min_band_transitions`` transitions fell in the band
   within the last ``band_window_s``, or there is no valid AVF — continuously for
   ``lost_hold_s``, the machine goes to stage 3 (mode ``auto`` only; mode ``events`` stays in
   stage 2, where the loop commands zero velocity while there are no features).
3. **classical servo** — IBVS on four points from the frame camera, at its frame rate. With
   ``reacquire`` on, a valid AVF on a non-flat histogram for ``reacquire_hold_s`` (the target
   accelerated again), or a valid AVF while the frame camera has no features, returns to 2.

Mode ``classical`` runs stage 3 from the start. :meth:`StageMachine.force` pins a stage by hand
(the app's buttons) until released. Every switch carries a reason in words.

The machine reads only these attributes of a pipeline result (duck-typed, so tests can hand
it plain objects): ``histogram_flat`` (bool), ``tau_b_us`` (float or None), ``classes``
(int array, one class per transition of the packet, 1 = band) and ``avf`` (None when invalid),
and, with the tracker as source, ``tracker`` (its result: ``points_px`` None when no cluster is tracked).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

MODES = ("auto", "events", "classical")
EVENT_SOURCES = ("avf", "tracker")
"""Where stage 2 takes its features: the paper's active visual features, or the event tracker."""
STAGE_NAMES = {1: "detect", 2: "AVF servo", 3: "classical servo"}
BAND_CLASS = 1
_TIME_TOL_S = 1e-9  # float sums of packet periods: 40 × 0.005 is 0.19999…


@dataclass(frozen=True)
class StageConfig:
    """Parameters of the stage machine (times in s, Δt in µs); the mode is the machine's own argument."""

    band_factor: float = 3.0
    """Band placed around τ_b: [τ_b / band_factor, τ_b · band_factor] (> 1)."""
    band_fixed_by_user: bool = False
    """True: never move the band; the pipeline's τ1, τ2 stay as the user set them."""
    min_band_transitions: int = 10
    """Fewer in-band transitions than this within ``band_window_s`` means the AVF is lost."""
    band_window_s: float = 0.05
    lost_hold_s: float = 0.2
    """The AVF must stay lost this long before stage 2 hands over to stage 3."""
    reacquire: bool = False
    reacquire_hold_s: float = 0.05

    def __post_init__(self) -> None:
        if not (math.isfinite(self.band_factor) and self.band_factor > 1):
            raise ValueError(f"StageConfig.band_factor must be > 1, got {self.band_factor!r}")
        if not (isinstance(self.min_band_transitions, int) and self.min_band_transitions >= 0):
            raise ValueError(
                f"StageConfig.min_band_transitions must be an integer >= 0, got {self.min_band_transitions!r}"
            )
        for name in ("band_window_s", "lost_hold_s", "reacquire_hold_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"StageConfig.{name} must be >= 0 (s), got {value!r}")


@dataclass(frozen=True)
class StageDecision:
    """What the machine decided at one update.

    ``stage`` 1, 2 or 3; ``reason`` why the machine is in that stage (the last switch);
    ``switched`` True at the update that changed the stage; ``band`` the (tau1_us, tau2_us)
    the machine wants the pipeline to use, or None to leave the pipeline's band alone;
    ``forced`` True while a stage is pinned by hand.
    """

    stage: int
    reason: str
    band: tuple[int, int] | None
    switched: bool = False
    forced: bool = False


def _check_source(source: str) -> str:
    if source not in EVENT_SOURCES:
        raise ValueError(f"source must be one of {EVENT_SOURCES}, got {source!r}")
    return source


def _check_mode(mode: str) -> str:
    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
    return mode


def _ms(us: float) -> str:
    return f"{us / 1000:.1f} ms"


class StageMachine:
    """Decides the stage from pipeline results; holds only timers, counters and the band.

    ``mode`` (one of :data:`MODES`) says which stages it may use: ``auto`` all three, ``events``
    stages 1–2, ``classical`` stage 3 only. ``source`` (one of :data:`EVENT_SOURCES`) is where
    stage 2 takes its features: ``"avf"`` (the paper's, rules above) or ``"tracker"`` (the event
    tracker, ``result.tracker``): then stage 1 hands over to stage 2 as soon as the tracker tracks a
    cluster — one supported and old enough that its centre averages the object's events over the
    tracker's τ_pos, not the first edge to fire (``TrackerConfig.tracked_min_age_taus``) — (no band is
    placed: the tracker needs no transitions), and the features count as lost while it has none
    (``lost_hold_s`` as for the AVF).
    """

    def __init__(self, config: StageConfig | None = None, mode: str = "auto", source: str = "avf") -> None:
        self.config = StageConfig() if config is None else config
        self.mode = _check_mode(mode)
        self.source = _check_source(source)
        self.reset()

    # ----------------------------------------------------------------- control
    def reset(self) -> None:
        """Back to the start: stage 1 (or 3 in classical mode), no band placed, nothing forced."""
        self._forced: int | None = None
        self._band: tuple[int, int] | None = None
        self._band_set_at_s = -math.inf
        self._counts: deque[tuple[float, int]] = deque()
        self._n_band = 0  # the sum of the counts in ``_counts``, kept as they come and go
        self._lost_since: float | None = None
        self._good_since: float | None = None
        self._lost_why = ""
        if self.mode == "classical":
            self._set(3, "classical mode: frame camera from the start")
        else:
            self._set(1, "start: detecting with the arm still")
        self._switched = False

    def reconfigure(self, config: StageConfig, mode: str | None = None, source: str | None = None) -> None:
        """Take new parameters (and a new ``mode`` or ``source``, None: keep it); a mode change moves
        the stage where that mode needs it."""
        if source is not None:
            self.source = _check_source(source)
        mode = self.mode if mode is None else _check_mode(mode)
        old_mode, self.config, self.mode = self.mode, config, mode
        if config.band_fixed_by_user:
            self._band = None
        if mode == old_mode or self._forced is not None:
            return
        if mode == "classical":
            self._set(3, "mode set to classical")
        elif self.stage == 3:
            self._set(1 if mode == "auto" else 2, f"mode set to {mode}")

    def force(self, stage: int | None) -> None:
        """Pin ``stage`` (1, 2 or 3) until ``force(None)`` releases it; the machine then goes on from there."""
        if stage is not None and stage not in STAGE_NAMES:
            raise ValueError(f"force(stage) takes 1, 2, 3 or None, got {stage!r}")
        if stage is None:
            if self._forced is not None:
                self._forced = None
                natural = 3 if self.mode == "classical" else self.stage
                if self.mode == "events" and natural == 3:
                    natural = 2
                self._set(natural, "released by user")
            return
        self._forced = stage
        self._set(stage, "forced by user")
        self._lost_since = self._good_since = None

    @property
    def stage(self) -> int:
        return self._stage

    @property
    def reason(self) -> str:
        return self._reason

    @property
    def forced(self) -> int | None:
        return self._forced

    @property
    def needs_classical(self) -> bool:
        """True when the frame camera's features are or may soon be needed (stage 3, or the AVF is
        being lost in auto mode): the loop renders the frame camera only then."""
        if self._stage == 3:
            return True
        return self.mode == "auto" and self._stage == 2 and self._lost_since is not None

    # ------------------------------------------------------------------ update
    def update(self, t_s: float, result, classical_available: bool) -> StageDecision:
        """Advance to time ``t_s`` (s) with the latest pipeline ``result`` (None: no new packet)."""
        self._switched = False
        lost, why = self._observe(t_s, result)
        if self._forced is not None:
            if self._stage == 1 and result is not None:
                self._place_band(t_s, result)
        elif self._stage == 1:
            self._detect(t_s, result)
        elif self._stage == 2:
            self._track(t_s, lost, why)
        else:
            self._classical(t_s, lost, classical_available, result)
        return StageDecision(self._stage, self._reason, self._band, self._switched, self._forced is not None)

    # ----------------------------------------------------------------- helpers
    def _set(self, stage: int, reason: str) -> None:
        if getattr(self, "_stage", None) != stage:
            self._switched = True
        self._stage, self._reason = stage, reason
        self._lost_since = self._good_since = None

    def _observe(self, t_s: float, result) -> tuple[bool, str]:
        """Count in-band transitions over the window and say whether the AVF counts as lost, and why."""
        if result is not None:
            classes = np.asarray(result.classes)
            n = int(np.count_nonzero(classes == BAND_CLASS))
            self._counts.append((t_s, n))
            self._n_band += n
        while self._counts and self._counts[0][0] <= t_s - self.config.band_window_s:
            self._n_band -= self._counts.popleft()[1]
        if result is None:
            return False, ""
        if self.source == "tracker":
            tracked = getattr(result, "tracker", None)
            return (
                (False, "") if tracked is not None and tracked.points_px is not None else (True, "no tracked cluster")
            )
        n_band = self._n_band
        if result.histogram_flat:
            return True, "histogram flat"
        if n_band < self.config.min_band_transitions:
            return True, (
                f"{n_band} in-band transitions < {self.config.min_band_transitions} "
                f"in {self.config.band_window_s:.2f} s"
            )
        if result.avf is None:
            return True, "no valid AVF"
        return False, ""

    def _place_band(self, t_s: float, result) -> bool:
        """Put the band around τ_b when it is dominant; True when the band in effect already holds τ_b."""
        if self.config.band_fixed_by_user:
            return True
        if result.histogram_flat or result.tau_b_us is None:
            return False
        tau_b = float(result.tau_b_us)
        f = self.config.band_factor
        if self._band is not None:
            lo, hi = self._band
            centre = math.sqrt(lo * hi)
            if centre / math.sqrt(f) <= tau_b <= centre * math.sqrt(f):
                return True
        self._band = (max(1, int(round(tau_b / f))), int(round(tau_b * f)))
        self._band_set_at_s = t_s
        return False

    def _detect(self, t_s: float, result) -> None:
        if result is None:
            return
        if self.source == "tracker":
            tracked = getattr(result, "tracker", None)
            if tracked is not None and tracked.points_px is not None:
                self._set(2, f"tracker: cluster {tracked.tracked_id} tracked (supported and old enough)")
            return
        band_ok = self._place_band(t_s, result)
        if band_ok and t_s > self._band_set_at_s and not result.histogram_flat and result.avf is not None:
            tau = "" if result.tau_b_us is None else f", dominant τ_b = {_ms(result.tau_b_us)}"
            self._set(2, f"AVF valid{tau}")

    def _track(self, t_s: float, lost: bool, why: str) -> None:
        if not lost:
            self._lost_since = None
            return
        if self._lost_since is None:
            self._lost_since = t_s
        self._lost_why = why
        held = t_s - self._lost_since
        if self.mode == "auto" and held >= self.config.lost_hold_s - _TIME_TOL_S:
            self._set(3, f"AVF lost for {held:.2f} s ({why})")

    def _classical(self, t_s: float, lost: bool, classical_available: bool, result) -> None:
        if self.mode == "classical" or not self.config.reacquire or result is None:
            return
        if lost:
            self._good_since = None
            return
        if not classical_available:
            self._set(2, "frame camera has no features, AVF valid")
            return
        if self._good_since is None:
            self._good_since = t_s
        held = t_s - self._good_since
        if held >= self.config.reacquire_hold_s - _TIME_TOL_S:
            self._set(2, f"AVF reacquired for {held:.2f} s")
