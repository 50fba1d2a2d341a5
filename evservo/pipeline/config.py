"""Parameters of the event pipeline, as frozen dataclasses with units in the names.

Every check raises ``ValueError`` naming the parameter and its allowed range, so a
bad slider value or TOML key is reported in words a user can act on. Change a
parameter with :func:`dataclasses.replace`; :meth:`evservo.pipeline.EventPipeline.reconfigure` takes
the new config between packets without a restart.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from ..events import DVS128, SensorSize
from .tracker_config import TrackerConfig

FILTER_KINDS = ("background_activity", "median", "none")


def _positive(owner: str, name: str, value: float) -> None:
    if not value > 0:
        raise ValueError(f"{owner}.{name} must be > 0, got {value!r}")


def _non_negative(owner: str, name: str, value: float) -> None:
    if not value >= 0:
        raise ValueError(f"{owner}.{name} must be >= 0, got {value!r}")


@dataclass(frozen=True)
class FilterConfig:
    """Noise filter.

    ``kind``: ``"background_activity"`` keeps an event when one of its 8 neighbours
    fired within ``correlation_time_us`` before it (dv-processing's
    BackgroundActivityNoiseFilter); ``"median"`` builds the event-count image of each
    ``median_window_us`` window (aligned to multiples of the window length), median-
    filters it with a ``median_kernel_px`` square kernel and keeps the events whose
    pixel survives (the paper's filter; it delays output by up to one window);
    ``"none"`` passes everything.
    """

    kind: str = "background_activity"
    correlation_time_us: int = 2000
    median_window_us: int = 5000
    median_kernel_px: int = 3

    def __post_init__(self) -> None:
        if self.kind not in FILTER_KINDS:
            raise ValueError(f"FilterConfig.kind must be one of {FILTER_KINDS}, got {self.kind!r}")
        _positive("FilterConfig", "correlation_time_us", self.correlation_time_us)
        _positive("FilterConfig", "median_window_us", self.median_window_us)
        if self.median_kernel_px not in (3, 5):
            raise ValueError(f"FilterConfig.median_kernel_px must be 3 or 5, got {self.median_kernel_px!r}")


@dataclass(frozen=True)
class ClassifyConfig:
    """Speed classes by transition time Δt (µs): fast Δt < tau1, band tau1 ≤ Δt ≤ tau2, slow Δt > tau2."""

    tau1_us: int = 50_000
    tau2_us: int = 1_000_000

    def __post_init__(self) -> None:
        _positive("ClassifyConfig", "tau1_us", self.tau1_us)
        if not self.tau1_us < self.tau2_us:
            raise ValueError(
                f"ClassifyConfig needs tau1_us < tau2_us, got tau1_us={self.tau1_us} >= tau2_us={self.tau2_us}; "
                "tau1 is the lower edge of the band of interest"
            )


@dataclass(frozen=True)
class HistogramConfig:
    """Rolling histogram of Δt over the last ``window_us`` µs of transitions.

    Bins are log-spaced from ``min_dt_us`` to ``max_dt_us`` (``bins`` of them), because
    Δt spans decades. The histogram is *flat* (no dominant transition time) when it has
    fewer than ``min_count`` transitions or its peak bin holds less than
    ``peak_ratio`` times the mean count per bin over all bins (``n / bins``; see
    ``histogram.py`` for why not the mean of the occupied bins).
    """

    window_us: int = 300_000
    bins: int = 48
    min_dt_us: int = 100
    max_dt_us: int = 4_000_000
    min_count: int = 30
    peak_ratio: float = 3.0

    def __post_init__(self) -> None:
        _positive("HistogramConfig", "window_us", self.window_us)
        if self.bins < 4:
            raise ValueError(f"HistogramConfig.bins must be >= 4, got {self.bins}")
        _positive("HistogramConfig", "min_dt_us", self.min_dt_us)
        if not self.min_dt_us < self.max_dt_us:
            raise ValueError("HistogramConfig needs min_dt_us < max_dt_us")
        _non_negative("HistogramConfig", "min_count", self.min_count)
        _positive("HistogramConfig", "peak_ratio", self.peak_ratio)


@dataclass(frozen=True)
class ClusterConfig:
    """Clusters within one class (the paper's equations 2–4).

    A transition joins a cluster when ``|τ − t_mean| < eps_us`` and its distance to the
    cluster centre is ``< r_px``. Means are running means whose weight saturates at
    ``memory`` members (an exponential moving average after that), so a long-lived
    cluster follows a moving object instead of averaging its whole path. A cluster that
    receives nothing for ``lifetime_us`` expires; two clusters whose centres come within
    ``r_px`` (and whose mean times within ``eps_us``) merge. At most ``max_clusters`` live
    per class.
    """

    eps_us: int = 50_000
    r_px: float = 25.0
    lifetime_us: int = 150_000
    memory: int = 32
    max_clusters: int = 32

    def __post_init__(self) -> None:
        _positive("ClusterConfig", "eps_us (ε)", self.eps_us)
        _positive("ClusterConfig", "r_px (r)", self.r_px)
        _positive("ClusterConfig", "lifetime_us", self.lifetime_us)
        if self.memory < 1:
            raise ValueError(f"ClusterConfig.memory must be >= 1, got {self.memory}")
        if not 1 <= self.max_clusters <= 1024:
            raise ValueError(f"ClusterConfig.max_clusters must be in 1..1024, got {self.max_clusters}")


@dataclass(frozen=True)
class FeatureConfig:
    """Active visual features from the tracked cluster.

    The ON→OFF and OFF→ON transitions of the tracked cluster within the last
    ``window_us`` µs are the two groups; each needs at least ``min_per_group`` of them
    for the AVF to be valid. ``tracked_class`` is the class whose biggest cluster is
    tracked (1 = band of interest).
    """

    window_us: int = 50_000
    min_per_group: int = 5
    tracked_class: int = 1

    def __post_init__(self) -> None:
        _positive("FeatureConfig", "window_us", self.window_us)
        if self.min_per_group < 1:
            raise ValueError(f"FeatureConfig.min_per_group must be >= 1, got {self.min_per_group}")
        if self.tracked_class not in (0, 1, 2):
            raise ValueError(
                f"FeatureConfig.tracked_class must be 0 (fast), 1 (band) or 2 (slow), got {self.tracked_class}"
            )


@dataclass(frozen=True)
class PipelineConfig:
    """The whole chain: filter → transitions → classify → histogram → clusters → AVF, and, when
    ``tracker`` is set (a :class:`~evservo.pipeline.tracker_config.TrackerConfig`), the event-driven
    cluster tracker on the filtered events beside it (None: not run)."""

    sensor_size: SensorSize = DVS128
    filter: FilterConfig = field(default_factory=FilterConfig)
    classify: ClassifyConfig = field(default_factory=ClassifyConfig)
    histogram: HistogramConfig = field(default_factory=HistogramConfig)
    cluster: ClusterConfig = field(default_factory=ClusterConfig)
    feature: FeatureConfig = field(default_factory=FeatureConfig)
    tracker: TrackerConfig | None = None

    def __post_init__(self) -> None:
        if self.tracker is not None and not isinstance(self.tracker, TrackerConfig):
            raise ValueError(
                f"PipelineConfig.tracker must be a TrackerConfig or None, got {type(self.tracker).__name__}"
            )
