"""GUI values ↔ the core's settings, as pure functions (no viser here).

Each slider is a :class:`SliderSpec` (the one way to declare a slider, also for the latency budget's:
:data:`evservo_app.race.budget.BUDGET_SLIDERS`) that reads its value out of a
:class:`evservo.loop.LoopSettings` and writes a value back by building a *new* settings
object along a dotted path (:mod:`evservo.loop.overrides`, as every override of the core). A value outside the
control's range raises ``ValueError`` naming the control, the range and the fix; the
core's own checks (``__post_init__`` of the frozen configs) raise theirs. Either way
the caller keeps the old settings: nothing else changes.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Generic, TypeVar

from evservo.loop.overrides import replace_path, replace_paths  # the one way settings change from outside

if TYPE_CHECKING:
    from evservo.loop import LoopSettings
    from evservo.pipeline.tracker_config import TrackerConfig

T = TypeVar("T")
"""A slider's target: the frozen dataclass whose field it shows."""

LOG_TAU_MIN = 2.0  # log10(100 µs)
LOG_TAU_MAX = 6.6  # log10(≈ 4 s)
LOG_TAU_STEP = 0.01
LOG_TAU_MIN_RANGE = 0.05  # the handles stay ≥ 12 % apart: τ1 < τ2 always


def get_path(obj: object, path: str) -> Any:
    """``get_path(s, "pipeline.cluster.r_px")`` is ``s.pipeline.cluster.r_px``."""
    for name in path.split("."):
        obj = getattr(obj, name)
    return obj


@dataclass(frozen=True)
class SliderSpec(Generic[T]):
    """One slider, the one way to declare one: its ``key``, ``label``, range and ``step`` (GUI units), its
    ``hint``, and the field it shows of its target ``T`` (a :class:`~evservo.loop.LoopSettings`, a
    :class:`~evservo_app.race.budget.LatencyBudget`: a frozen dataclass).

    The field is at the dotted ``path``, stored as the GUI value × ``scale`` (1000: shown in ms, stored
    in µs), rounded to an int when ``integer``. A field that depends on other settings (the filter
    window of the filter kind in force, the tracker's defaults) gives ``read(target)`` and
    ``write(target, stored_value)`` instead of a ``path`` (None)."""

    key: str
    label: str
    min: float
    max: float
    step: float
    hint: str
    path: str | None = None
    scale: float = 1.0
    integer: bool = False
    read: Callable[[T], float] | None = None
    write: Callable[[T, float], T] | None = None

    def __post_init__(self) -> None:
        by_path = self.path is not None and self.read is None and self.write is None
        if not by_path and (self.path is not None or self.read is None or self.write is None):
            raise ValueError(f"slider {self.key!r}: give a path, or read and write, not both")

    def get(self, target: T) -> float:
        """The value this slider shows for ``target`` (GUI units)."""
        stored = self.read(target) if self.read is not None else get_path(target, self.path)
        return float(stored) / self.scale

    def stored(self, value: float) -> int | float:
        """The field's value for GUI value ``value``."""
        return int(round(value * self.scale)) if self.integer else float(value * self.scale)

    def set(self, target: T, value: float) -> T:
        """A copy of ``target`` with this slider's field at GUI value ``value`` (unchecked; see :meth:`apply`)."""
        if self.write is not None:
            return self.write(target, self.stored(value))
        return replace_path(target, self.path, self.stored(value))

    def clamp(self, value: float) -> float:
        """``value`` within the slider's range (what its handle can show)."""
        return min(max(value, self.min), self.max)

    def check(self, value: float) -> float:
        if not isinstance(value, (int, float)) or not math.isfinite(value) or not self.min <= value <= self.max:
            raise ValueError(
                f"{self.label} must be between {self.min:g} and {self.max:g}, got {value!r}; "
                f"type a value in that range or drag the slider"
            )
        return float(value)

    def apply(self, settings: T, value: float) -> T:
        """New settings with this control at ``value`` (raises ValueError, settings untouched)."""
        return self.set(settings, self.check(value))


def set_all(target: T, values: dict[SliderSpec[T], float]) -> T:
    """``target`` with each slider of ``values`` (each on a ``path``) at its GUI value, in one
    :func:`replace_paths`: the target's checks run once, on the final combination (unchecked ranges)."""
    missing = [spec.key for spec in values if spec.path is None]
    if missing:
        raise ValueError(f"set_all needs sliders on a path; {missing} compute theirs")
    return replace_paths(target, {spec.path: spec.stored(v) for spec, v in values.items()})


def _filter_field(settings: LoopSettings) -> str:
    kind = settings.pipeline.filter.kind
    return "pipeline.filter.median_window_us" if kind == "median" else "pipeline.filter.correlation_time_us"


def _read_filter_window_us(settings: LoopSettings) -> float:
    return get_path(settings, _filter_field(settings))


def _write_filter_window_us(settings: LoopSettings, us: float) -> LoopSettings:
    return replace_path(settings, _filter_field(settings), max(1, us))


SLIDERS: tuple[SliderSpec[LoopSettings], ...] = (
    SliderSpec(
        "eps",
        "ε (ms)",
        1,
        500,
        1,
        "time tolerance of a cluster: |τ − t̄| < ε",
        "pipeline.cluster.eps_us",
        1000.0,
        integer=True,
    ),
    SliderSpec(
        "r",
        "r (px)",
        1,
        64,
        0.5,
        "distance tolerance of a cluster (event-camera pixels)",
        "pipeline.cluster.r_px",
    ),
    SliderSpec(
        "lambda",
        "λ (1/s)",
        0.5,
        150,
        0.5,
        "IBVS gain on stage 2's event source: v = −λ L⁺ (s − s_d); a change of source loads its own (the map's pick)",
        "lambda_per_s",
    ),
    SliderSpec(
        "lambda_classical",
        "λ classical (1/s)",
        0.5,
        60,
        0.5,
        "IBVS gain on the conventional camera (stage 3, 30 frames/s)",
        "lambda_classical_per_s",
    ),
    SliderSpec(
        "filter_window",
        "filter window (ms)",
        0.1,
        50,
        0.1,
        "background activity: correlation time; median: window length (the kind chosen above)",
        scale=1000.0,
        integer=True,
        read=_read_filter_window_us,
        write=_write_filter_window_us,
    ),
    SliderSpec(
        "window",
        "AVF window (ms)",
        5,
        500,
        1,
        "transitions of the tracked cluster within this window build the AVF (and the event image)",
        "pipeline.feature.window_us",
        1000.0,
        integer=True,
    ),
    SliderSpec(
        "speed",
        "robot speed (×)",
        0.1,
        3,
        0.05,
        "the robots' paths play this much faster (same geometry; speeds ×, accelerations ײ)",
        "robot_speed_scale",
    ),
)
SLIDER_BY_KEY = {spec.key: spec for spec in SLIDERS}


TAU_MIN_US = 100
"""The smallest τ the controls take (µs): 10^LOG_TAU_MIN, the range slider's left end."""
TAU_MAX_US = int(round(10**LOG_TAU_MAX))
"""The largest τ the controls take (µs): 10^LOG_TAU_MAX ≈ 3.98 s, the range slider's right end."""
TAU_FIELD_STEP_MS = 0.001
"""Resolution of the τ1 and τ2 number fields (ms): 1 µs, the unit τ is stored in."""


def band_of(settings: LoopSettings) -> tuple[int, int]:
    """(τ1, τ2) in µs of ``settings`` (the band the loop uses when it is fixed by the user)."""
    c = settings.pipeline.classify
    return (int(c.tau1_us), int(c.tau2_us))


def log_of_band(band_us: tuple[float, float]) -> tuple[float, float]:
    """(log10 τ1, log10 τ2) of a band in µs, rounded to the range slider's step and kept on its track."""
    return tuple(min(max(round(math.log10(max(t, 1.0)), 2), LOG_TAU_MIN), LOG_TAU_MAX) for t in band_us)


def taus_to_log(settings: LoopSettings) -> tuple[float, float]:
    """(log10 τ1, log10 τ2), τ in µs, rounded to the slider's step."""
    return log_of_band(band_of(settings))


def ms_of_band(band_us: tuple[float, float]) -> tuple[float, float]:
    """(τ1, τ2) of a band in µs as the number fields show them: ms, to 1 µs."""
    return tuple(round(t / 1000.0, 3) for t in band_us)


def check_band_us(tau1_us: object, tau2_us: object) -> tuple[int, int]:
    """A band (µs) the controls accept: two finite numbers, TAU_MIN_US ≤ τ1 < τ2 ≤ TAU_MAX_US; rounded to
    whole µs. Raises ValueError naming the values, the range and the fix."""
    lo_ms, hi_ms = TAU_MIN_US / 1000, TAU_MAX_US / 1000
    for name, v in (("τ1", tau1_us), ("τ2", tau2_us)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ValueError(f"{name} must be a number of ms between {lo_ms:g} and {hi_ms:g}, got {v!r}")
    tau1, tau2 = int(round(tau1_us)), int(round(tau2_us))
    if not (TAU_MIN_US <= tau1 < tau2 <= TAU_MAX_US):
        raise ValueError(
            f"τ1/τ2 must satisfy {lo_ms:g} ms ≤ τ1 < τ2 ≤ {hi_ms:g} ms, got τ1 = {tau1 / 1000:g} ms, "
            f"τ2 = {tau2 / 1000:g} ms; type a τ1 below τ2 (both positive) or drag the range slider"
        )
    return tau1, tau2


def band_from_log(values: tuple[float, ...]) -> tuple[int, int]:
    """The band (µs) of the range slider's (log10 τ1, log10 τ2); raises ValueError for crossed or bad values."""
    if len(values) != 2 or not all(isinstance(v, (int, float)) and math.isfinite(v) for v in values):
        raise ValueError(f"τ1/τ2 needs two numbers, got {values!r}")
    a, b = float(values[0]), float(values[1])
    if not (LOG_TAU_MIN <= a < b <= LOG_TAU_MAX):
        raise ValueError(
            f"τ1/τ2 must satisfy {10**LOG_TAU_MIN / 1000:g} ms ≤ τ1 < τ2 ≤ {10**LOG_TAU_MAX / 1e6:.1f} s, "
            f"got 10^{a:g}, 10^{b:g} µs"
        )
    return check_band_us(10**a, 10**b)


def set_band(settings: LoopSettings, band_us: tuple[int, int]) -> LoopSettings:
    """New settings with τ1, τ2 = ``band_us`` (µs, checked by :func:`check_band_us`); the band is then the
    user's (fixed: stage 1 no longer places it)."""
    tau1, tau2 = check_band_us(*band_us)
    changes: dict[str, object] = {"pipeline.classify.tau1_us": tau1, "pipeline.classify.tau2_us": tau2}
    if has_path(settings, "stages.band_fixed_by_user"):
        changes["stages.band_fixed_by_user"] = True
    return replace_paths(settings, changes)


def set_taus_from_log(settings: LoopSettings, values: tuple[float, ...]) -> LoopSettings:
    """New settings with τ1 = 10^a µs, τ2 = 10^b µs; the band is then the user's (fixed)."""
    return set_band(settings, band_from_log(values))


def band_fixed(settings: LoopSettings) -> bool:
    """Whether the user fixed the band (else stage 1 places it around τ_b: 'Band follows τ_b')."""
    return bool(getattr(getattr(settings, "stages", None), "band_fixed_by_user", False))


def has_path(obj: object, path: str) -> bool:
    try:
        get_path(obj, path)
    except AttributeError:
        return False
    return True


def format_us(us: float | None) -> str:
    """Human units for a Δt: µs, ms or s."""
    if us is None or not math.isfinite(us):
        return "–"
    if us < 1000:
        return f"{us:.0f} µs"
    if us < 1_000_000:
        return f"{us / 1000:.3g} ms"
    return f"{us / 1e6:.3g} s"


def tracker_of(settings: LoopSettings) -> TrackerConfig:
    """The tracker config in force: the settings' own, or the defaults the loop runs when it is stage 2's
    source (:meth:`evservo.loop.ClosedLoop._effective_pipeline`)."""
    from evservo.pipeline.tracker_config import TrackerConfig

    return settings.pipeline.tracker if settings.pipeline.tracker is not None else TrackerConfig()


def _tracker_spec(
    key: str, label: str, lo: float, hi: float, step: float, hint: str, field: str, scale: float
) -> SliderSpec[LoopSettings]:
    """A slider on ``TrackerConfig.field``, shown as ``field / scale`` (e.g. µs → ms with scale 1000); with
    no tracker config in the settings, it shows and changes the defaults the loop runs (:func:`tracker_of`)."""
    from evservo.pipeline.tracker_config import TrackerConfig

    def read(s: LoopSettings) -> float:
        return getattr(tracker_of(s), field)

    def write(s: LoopSettings, value: float) -> LoopSettings:
        return replace_path(s, "pipeline.tracker", dataclasses.replace(tracker_of(s), **{field: value}))

    integer = isinstance(getattr(TrackerConfig(), field), int)
    return SliderSpec(key, label, lo, hi, step, hint, scale=scale, integer=integer, read=read, write=write)


TRACKER_SLIDERS: tuple[SliderSpec[LoopSettings], ...] = (
    _tracker_spec(
        "trk_radius",
        "new cluster radius (px)",
        3.2,
        51.2,
        0.1,
        "half-extent of a new cluster (jAER clusterSize 0.1 × 128 px = 12.8); within the min and max radius",
        "initial_radius_px",
        1.0,
    ),
    _tracker_spec(
        "trk_claim",
        "claim scale (×)",
        1.0,
        10.0,
        0.1,
        "an event joins a cluster inside its ellipse scaled by this (jAER surround 2)",
        "claim_scale",
        1.0,
    ),
    _tracker_spec(
        "trk_pos_tau",
        "position τ (ms)",
        1,
        500,
        1,
        "time constant of the event mass weighting position and shape (25 ms, an assumption)",
        "position_tau_us",
        1000.0,
    ),
    _tracker_spec(
        "trk_vel_tau",
        "velocity τ (ms)",
        1,
        2000,
        1,
        "low-pass of the velocity (jAER velocityTauMs 100)",
        "velocity_tau_us",
        1000.0,
    ),
    _tracker_spec(
        "trk_sup_tau",
        "support τ (ms)",
        1,
        200,
        1,
        "decay of a cluster's support, an event mass (jAER clusterMassDecayTauUs 10 ms)",
        "support_tau_us",
        1000.0,
    ),
    _tracker_spec(
        "trk_threshold",
        "support threshold (events)",
        1,
        200,
        1,
        "a cluster is supported while its support is at least this (jAER 10); it drives the arm once it is "
        "also the min tracked age old",
        "support_threshold",
        1.0,
    ),
    _tracker_spec(
        "trk_max",
        "max clusters",
        1,
        32,
        1,
        "live clusters at most (jAER maxNumClusters 10)",
        "max_clusters",
        1.0,
    ),
    _tracker_spec(
        "trk_switch",
        "switch ratio (×)",
        1.0,
        10.0,
        0.1,
        "another cluster becomes the tracked one when its support exceeds the tracked one's by this",
        "switch_ratio",
        1.0,
    ),
    _tracker_spec(
        "trk_min_age",
        "min tracked age (τ_pos)",
        0.0,
        4.0,
        0.1,
        "a supported cluster becomes the tracked one (drives the arm) only this many position τ after its "
        "birth: younger, its centre is its first edge's events, not the object's (1; 0 the old rule)",
        "tracked_min_age_taus",
        1.0,
    ),
)
SLIDER_BY_KEY.update({spec.key: spec for spec in TRACKER_SLIDERS})

SOURCE_LABELS = {"avf": "AVF (paper)", "tracker": "event tracker"}
SOURCE_BY_LABEL = {v: k for k, v in SOURCE_LABELS.items()}
