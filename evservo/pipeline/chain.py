"""The event pipeline as one object: filter → transitions → classes → histogram → clusters → AVF.

Feed packets in time order with :meth:`EventPipeline.process`; each call returns a
frozen :class:`PipelineResult`. The state of every stage lives across packets, so the
filtered events, transitions, classes, cluster ids and clusters of a stream do not
depend on where it is cut into packets. What is judged *at the end of a packet* — the
histogram window, the live clusters, the tracked cluster and its AVF — refers to the
packet's end time ``t_us``.

Empty packets are normal (a quiet millisecond). Pass ``t_end_us`` (the sensor sample
time) to move the clock on; the windows slide to it. The AVF is then still computed
from the transitions in the feature window: it stays valid while the window holds
enough of them and becomes ``None`` once they have aged out (no packet is treated
specially because it happens to be empty).

:meth:`EventPipeline.reconfigure` takes a new :class:`PipelineConfig` between packets without a
restart: thresholds and tolerances apply from the next packet on (transitions already
classified keep their class). A new correlation time of the background-activity filter
keeps its memory of recent activity; any other change of the filter (its kind, the median
window or kernel) builds a new filter whose memory starts empty, so for up to one
correlation time (or median window) after the change it keeps fewer events; the events a
median filter still held back are flushed and lead the next packet's output, so none are
lost. A new tracked class empties the member windows (the AVF returns after one feature
window); a new ``max_clusters`` drops the clusters; a new tracker config starts the tracker
afresh; a new sensor size resets everything.
Cluster ids are never reused by one pipeline object, across :meth:`EventPipeline.reset` too.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..events import empty_events, validate_events
from .classify import classify_with_counts
from .clusters import ClusterTracker
from .config import PipelineConfig
from .features import AVF, FeatureExtractor
from .histogram import DtHistogram
from .tracker import EventTracker, TrackerResult
from .transitions import TransitionDetector


@dataclass(frozen=True)
class PipelineResult:
    """What one packet produced; arrays are the packet's own (not views of the pipeline state).

    ``t_us`` end of the packet (µs); ``events`` the input and ``filtered`` the events the
    noise filter kept (EVENT_DTYPE); ``transitions`` (TRANSITION_DTYPE), with ``classes``
    (uint8: 0 fast, 1 band, 2 slow) and ``cluster_ids`` (int32, −1 none) per transition;
    the Δt histogram of the window (``histogram_counts``, ``histogram_edges_us``,
    ``tau_b_us`` or None, ``histogram_flat``); ``clusters`` live at ``t_us`` (CLUSTER_DTYPE);
    ``avf`` or None; ``tracked_cluster_id`` (−1 none); ``class_counts`` (3,) transitions of
    this packet per class; ``tracker``: the event tracker's result at ``t_us`` when the config
    runs it, else None.
    """

    t_us: int
    events: np.ndarray
    filtered: np.ndarray
    transitions: np.ndarray
    classes: np.ndarray
    cluster_ids: np.ndarray
    histogram_counts: np.ndarray
    histogram_edges_us: np.ndarray
    tau_b_us: float | None
    histogram_flat: bool
    clusters: np.ndarray
    avf: AVF | None
    tracked_cluster_id: int
    class_counts: np.ndarray
    tracker: TrackerResult | None = None

    @property
    def n_fast(self) -> int:
        return int(self.class_counts[0])

    @property
    def n_band(self) -> int:
        return int(self.class_counts[1])

    @property
    def n_slow(self) -> int:
        return int(self.class_counts[2])


def _make_filter(cfg, sensor_size):
    from .filters import make_filter  # written alongside; imported late so the rest loads without it

    return make_filter(cfg, sensor_size)


class EventPipeline:
    """The whole chain for one sensor; see the module docstring for packet and reconfigure semantics."""

    def __init__(self, config: PipelineConfig | None = None) -> None:
        self._config = PipelineConfig() if config is None else config
        self._build()

    def _build(self) -> None:
        cfg = self._config
        first_id = self._clusters.next_id if hasattr(self, "_clusters") else 0  # ids are never reused
        self._filter = _make_filter(cfg.filter, cfg.sensor_size)
        self._transitions = TransitionDetector(cfg.sensor_size)
        self._histogram = DtHistogram(cfg.histogram)
        self._clusters = ClusterTracker(
            cfg.cluster, cfg.sensor_size, cfg.feature.tracked_class, cfg.feature.window_us, first_id=first_id
        )
        self._features = FeatureExtractor(cfg.feature)
        self._tracker = None if cfg.tracker is None else EventTracker(cfg.tracker, cfg.sensor_size)
        self._t_us: int | None = None
        self._carry = None  # events a replaced filter still held back; they lead the next output

    @property
    def config(self) -> PipelineConfig:
        return self._config

    @property
    def label_map(self) -> np.ndarray:
        """(3, height, width) int32: per class, id of the cluster that last claimed each pixel (−1 none).

        A view of the live state, updated by the next packet: copy it to keep it.
        """
        return self._clusters.label_map

    @property
    def clusters(self) -> ClusterTracker:
        """The cluster stage (its label map, member windows, live clusters)."""
        return self._clusters

    @property
    def histogram(self) -> DtHistogram:
        """The Δt histogram stage (latest snapshot, τ_b, flatness)."""
        return self._histogram

    @property
    def t_us(self) -> int | None:
        """End time of the latest packet (µs); None before the first."""
        return self._t_us

    def reset(self) -> None:
        """Forget everything (filter memory, pixel runs, histogram, clusters, tracked cluster, clock).

        Cluster ids go on increasing: an id is never reused by the same pipeline object.
        """
        self._build()

    def reconfigure(self, config: PipelineConfig) -> None:
        """Take a new config between packets; see the module docstring for what each change resets."""
        if not isinstance(config, PipelineConfig):
            raise ValueError(f"reconfigure needs a PipelineConfig, got {type(config).__name__}")
        old, self._config = self._config, config
        if config.sensor_size != old.sensor_size:
            self._build()
            return
        if config.filter != old.filter:
            if config.filter.kind == old.filter.kind == "background_activity":
                self._filter.correlation_time_us = config.filter.correlation_time_us  # keeps its time map
            else:
                held = self._filter.flush()
                self._carry = held if held.size else None
                self._filter = _make_filter(config.filter, config.sensor_size)
        if config.tracker != old.tracker:  # a new tracker config starts the tracker afresh
            self._tracker = None if config.tracker is None else EventTracker(config.tracker, config.sensor_size)
        self._histogram.reconfigure(config.histogram)
        self._clusters.reconfigure(config.cluster, config.feature.tracked_class, config.feature.window_us)
        self._features.reconfigure(config.feature)

    def process(self, packet: np.ndarray, t_end_us: int | None = None, validated: bool = False) -> PipelineResult:
        """Run one packet (EVENT_DTYPE, time-sorted, after the previous packet) through the chain.

        ``t_end_us``: the packet's end time (µs), needed to move the clock on with an empty
        packet; it must not be before the packet's last event. Default: the last event's time
        (or the previous end for an empty packet).
        """
        cfg = self._config
        if not validated:  # ``validated``: the producer guarantees the dtype, order and bounds (the DVS model)
            validate_events(packet, cfg.sensor_size)
        t_us = self._end_time(packet, t_end_us)
        if t_end_us is not None and cfg.filter.kind == "median":
            filtered = self._filter.process(packet, t_us)  # windows ending by t_us are complete
        else:
            filtered = self._filter.process(packet)
        if self._carry is not None:
            filtered, self._carry = np.concatenate((self._carry, filtered)), None
        return self._run(packet, filtered, t_us)

    def flush(self, t_end_us: int | None = None) -> PipelineResult:
        """End of stream: run the events the filter still holds back (median filter) through the chain."""
        t_us = self._end_time(empty_events(), t_end_us)
        held = self._filter.flush()
        if self._carry is not None:
            held, self._carry = np.concatenate((self._carry, held)), None
        return self._run(empty_events(), held, t_us)

    def _run(self, packet: np.ndarray, filtered: np.ndarray, t_us: int) -> PipelineResult:
        cfg = self._config
        transitions = self._transitions.process(filtered, validated=True)
        classes, counts = classify_with_counts(transitions["dt"], cfg.classify)
        hist = self._histogram.update(transitions, t_us)
        cluster_ids = self._clusters.process(transitions, classes, validated=True)
        self._clusters.advance(t_us)
        live = self._clusters.live_clusters(t_us)
        avf = self._features.update(self._clusters.window_members(), t_us)
        tracked = None if self._tracker is None else self._tracker.process(filtered, t_us)
        self._t_us = t_us
        return PipelineResult(
            t_us,
            packet,
            filtered,
            transitions,
            classes,
            cluster_ids,
            hist.counts,
            hist.edges_us,
            hist.tau_b_us,
            hist.flat,
            live,
            avf,
            self._features.tracked_id,
            counts,
            tracked,
        )

    def _end_time(self, packet: np.ndarray, t_end_us: int | None) -> int:
        """The packet's end time; checks that the stream goes forward across packets."""
        prev = self._t_us
        last = prev
        if packet.shape[0]:
            first, last = int(packet["t"][0]), int(packet["t"][-1])
            if prev is not None and first < prev:
                raise ValueError(
                    f"events must be sorted across packets: this packet starts at {first} µs, before the previous "
                    f"packet's end at {prev} µs; feed packets in time order or call reset()"
                )
        if t_end_us is None:
            return 0 if last is None else last
        t_end = int(t_end_us)
        if last is not None and t_end < last:
            raise ValueError(
                f"t_end_us must be >= the packet's last event time and the previous packet's end ({last} µs), "
                f"got {t_end}"
            )
        return t_end
