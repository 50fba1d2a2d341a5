"""The closed loop's live tunables: what a GUI or the command line may change while it runs.

:class:`LoopSettings` is frozen: build a new one with :func:`dataclasses.replace` and hand it to
:meth:`evservo.loop.ClosedLoop.apply`; it takes effect at the next step. A :class:`~evservo.loop.Scenario`
carries the settings a run starts with.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

from ..axis import AXIS_CONFIDENCE_MIN, check_axis_confidence_min
from ..control.arm import ArmControllerConfig
from ..control.classical import ClassicalConfig
from ..control.estimator import ESTIMATORS, EstimatorConfig
from ..control.rotation import check_rotation_rule
from ..control.stages import EVENT_SOURCES, MODES, StageConfig
from ..pipeline.config import PipelineConfig
from .gains import FRAME_GAIN_PER_S, SOURCE_GAIN_PER_S, source_gain_per_s

DEFAULT_PIPELINE = PipelineConfig()
"""The loop's pipeline: the pipeline's own defaults (the background-activity filter at 2 ms, as
dv-processing's BackgroundActivityNoiseFilter). With the DVS sampled every 1 ms or finer the edges'
events come continuously; 20 ms, which a 125 Hz sampling once needed, changes the sudden start's
latency and error by under 1 % (0.1 and 0.5 m/s, events mode)."""
DEFAULT_ESTIMATOR_EVENTS = EstimatorConfig(sigma_px=5.0)
"""The event features' estimator: σ 5 DVS px, between the centre's spread about the true image position
measured on the sudden start at 0.3 m/s (two-tone top, seed 0; ``scripts/measure_feature_sigma.py``,
docs/results.md): AVF 7.0 px at λ 2 /s and 4.3 px at 8 /s, the event tracker 2.4 px at 4 /s. Most of
it is slow (the AVF's centre shifts with the motion); the packet-to-packet part is 0.2–0.6 px."""
DEFAULT_ESTIMATOR_FRAMES = EstimatorConfig(sigma_px=0.15)
"""The frame camera's estimator: σ 0.15 frame-camera px, its centroid's spread about the true centre at
the frame's exposure midpoint, measured likewise (0.14 px, classical mode at 30 /s)."""


@dataclass(frozen=True)
class LoopSettings:
    """Everything about the loop a user may change while it runs.

    - ``pipeline``: the event pipeline's parameters; its ``classify`` band is the user's and is
      used as is when ``stages.band_fixed_by_user``, else stage 1 places the band around τ_b.
    - ``lambda_per_s``: IBVS gain on the event features (stage 2, 1/s); ``lambda_classical_per_s``:
      on the frame camera (stage 3, 1/s). Each source has its own rate and latency, hence its own
      stable gain; the defaults are the map's picks (:mod:`evservo.loop.gains`): 4 /s for the AVF on
      the two-tone top and 30 /s for the frame camera at its default pipeline. Another source or top
      carries its own gain through :meth:`with_source` (the tracker 90 /s; the AVF
      8 /s on the textured top, whose built-in scenario sets it).
    - ``source``: where stage 2 takes its features, one of :data:`~evservo.control.stages.EVENT_SOURCES`:
      ``"avf"`` (the paper's active visual features) or ``"tracker"`` (the event tracker, run with
      ``pipeline.tracker`` or its defaults).
    - ``mode``: ``auto`` (the paper's three stages), ``events`` (event features only) or ``classical``
      (frame camera only); ``forced_stage``: 1, 2, 3 or None. A change of ``forced_stage``
      between two applied settings forces (or releases) the stage.
    - ``robot_speed_scale``: the robots' paths play this much faster (> 0): path time runs at
      ``scale ×`` sim time, so speeds scale by it, accelerations by its square, the geometry stays.
    - ``feedforward``: add the target's image velocity measured from the AVF (stage 2).
    - ``stages``: the stage machine's timing and thresholds; ``arm``: redundancy and hold terms;
      ``classical``: segmentation of the frame camera's image.
    - ``render_rgb``: render the frame camera at its frame rate even when the classical source
      is not needed (for display).
    - ``feedforward_smoothing_s``: time constant of the low-pass on the measured target velocity.
    - ``rotation_rule``: when IBVS commands ωz besides (vx, vy), for every source alike (the AVF, the
      event tracker, the frame camera; :mod:`evservo.control.rotation`): ``"gated"`` (default) only
      while the features' axis confidence is at least ``axis_confidence_min`` (in [0, 1],
      dimensionless; the default :data:`evservo.axis.AXIS_CONFIDENCE_MIN` rests on stated
      assumptions, see :mod:`evservo.axis`), ``"always"`` (the paper's (vx, vy, ωz), the old
      behaviour) or ``"never"`` (translation only). It replaces the AVF-only ``avf_rotation`` flag
      (``avf_rotation=False`` was ``"never"`` for the event sources, the frame camera kept ωz).
    - ``estimator``: one of :data:`~evservo.control.estimator.ESTIMATORS`. ``"kalman"``: a
      constant-velocity Kalman filter per source (:mod:`evservo.control.target_estimate`) whose
      velocity is the feed-forward (when ``feedforward``) and whose prediction stands in for missing
      features for up to its ``max_bridge_s``; ``"none"``: the features as measured and the low-pass
      feed-forward of ``feedforward_smoothing_s``. Both sensors get it or neither does.
    - ``estimator_events``, ``estimator_frames``: the filter's parameters for the event features
      (stage 2, DVS px) and for the frame camera's (stage 3, its px).
    """

    pipeline: PipelineConfig = DEFAULT_PIPELINE
    lambda_per_s: float = SOURCE_GAIN_PER_S[("avf", "two_tone")]
    lambda_classical_per_s: float = FRAME_GAIN_PER_S
    mode: str = "auto"
    source: str = "avf"
    forced_stage: int | None = None
    robot_speed_scale: float = 1.0
    feedforward: bool = False
    stages: StageConfig = field(default_factory=StageConfig)
    arm: ArmControllerConfig = field(default_factory=ArmControllerConfig)
    classical: ClassicalConfig = field(default_factory=ClassicalConfig)
    render_rgb: bool = False
    feedforward_smoothing_s: float = 0.03
    rotation_rule: str = "gated"
    axis_confidence_min: float = AXIS_CONFIDENCE_MIN
    estimator: str = "none"
    estimator_events: EstimatorConfig = DEFAULT_ESTIMATOR_EVENTS
    estimator_frames: EstimatorConfig = DEFAULT_ESTIMATOR_FRAMES

    def __post_init__(self) -> None:
        for name, cls in (
            ("pipeline", PipelineConfig),
            ("stages", StageConfig),
            ("arm", ArmControllerConfig),
            ("classical", ClassicalConfig),
            ("estimator_events", EstimatorConfig),
            ("estimator_frames", EstimatorConfig),
        ):
            if not isinstance(getattr(self, name), cls):
                raise ValueError(
                    f"LoopSettings.{name} must be a {cls.__name__}, got {type(getattr(self, name)).__name__}"
                )
        for name in ("lambda_per_s", "lambda_classical_per_s", "robot_speed_scale"):
            v = getattr(self, name)
            if isinstance(v, bool) or not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"LoopSettings.{name} must be > 0, got {v!r}")
        if not self.feedforward_smoothing_s >= 0:
            raise ValueError(
                f"LoopSettings.feedforward_smoothing_s must be >= 0 (s), got {self.feedforward_smoothing_s!r}"
            )
        if self.mode not in MODES:
            raise ValueError(f"LoopSettings.mode must be one of {MODES}, got {self.mode!r}")
        if self.source not in EVENT_SOURCES:
            raise ValueError(f"LoopSettings.source must be one of {EVENT_SOURCES}, got {self.source!r}")
        if self.estimator not in ESTIMATORS:
            raise ValueError(f"LoopSettings.estimator must be one of {ESTIMATORS}, got {self.estimator!r}")
        if self.forced_stage not in (None, 1, 2, 3):
            raise ValueError(f"LoopSettings.forced_stage must be 1, 2, 3 or None, got {self.forced_stage!r}")
        check_rotation_rule(self.rotation_rule, "LoopSettings.rotation_rule")
        check_axis_confidence_min(self.axis_confidence_min, "LoopSettings.axis_confidence_min")
        for name in ("feedforward", "render_rgb"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"LoopSettings.{name} must be true or false, got {getattr(self, name)!r}")

    def with_source(self, source: str, robot_top: str) -> LoopSettings:
        """These settings with stage 2 on ``source`` at that source's own gain on ``robot_top`` (1/s,
        :func:`evservo.loop.gains.source_gain_per_s`)."""
        return replace(self, source=source, lambda_per_s=source_gain_per_s(source, robot_top))
