"""The event pipeline: noise filter → transitions → classes → histogram → clusters → AVF.

:class:`EventPipeline` (``chain.py``) runs the whole chain packet by packet; each stage
is also usable alone (pure function core, small stateful class where state crosses packets).
:class:`EventTracker` (``tracker.py``) is the event-by-event cluster tracker, a feature source
that needs no transitions; it runs on the filtered events (``PipelineResult.filtered``).
"""

from .chain import EventPipeline, PipelineResult
from .classify import BAND, CLASS_NAMES, FAST, N_CLASSES, SLOW, class_counts, classify, classify_with_counts
from .clusters import CLUSTER_DTYPE, ClusterTracker, WindowMembers
from .config import (
    ClassifyConfig,
    ClusterConfig,
    FeatureConfig,
    FilterConfig,
    HistogramConfig,
    PipelineConfig,
)
from .features import AVF, FeatureExtractor, avf_from_points
from .histogram import DtHistogram, HistogramSnapshot, histogram_edges_us, judge_histogram
from .tracker import TRACKER_CLUSTER_DTYPE, EventTracker, TrackerResult
from .tracker_config import TrackerConfig
from .transitions import TRANSITION_DTYPE, TransitionDetector, empty_transitions

__all__ = [
    "AVF",
    "BAND",
    "CLASS_NAMES",
    "CLUSTER_DTYPE",
    "ClassifyConfig",
    "ClusterConfig",
    "ClusterTracker",
    "DtHistogram",
    "EventPipeline",
    "EventTracker",
    "FAST",
    "FeatureConfig",
    "FeatureExtractor",
    "FilterConfig",
    "HistogramConfig",
    "HistogramSnapshot",
    "N_CLASSES",
    "PipelineConfig",
    "PipelineResult",
    "SLOW",
    "TRACKER_CLUSTER_DTYPE",
    "TRANSITION_DTYPE",
    "TrackerConfig",
    "TrackerResult",
    "TransitionDetector",
    "WindowMembers",
    "avf_from_points",
    "class_counts",
    "classify",
    "classify_with_counts",
    "empty_transitions",
    "histogram_edges_us",
    "judge_histogram",
]
