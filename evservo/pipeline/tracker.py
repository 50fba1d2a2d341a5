"""Event-by-event cluster tracker in the spirit of jAER's RectangularClusterTracker (stage-2 features).

Runs on noise-filtered events (``PipelineResult.filtered``, or :mod:`evservo.pipeline.filters`)
and needs no transitions: each event moves its cluster, at the event rate. Image frame: pixels,
x right, y down, origin at the top-left pixel's centre; times in µs; velocities in px/s.

Per event, at its own time t (numba: ``_tracker_loop.py``, ``_tracker_kernels.py``):

1. *Claim*: every live cluster is extrapolated to t with its velocity; the event goes to the
   cluster in whose claim ellipse (half-extents × ``claim_scale``, along its major axis) it lies
   deepest (smallest scaled distance); ties go to the lower slot.
2. *Update* (mixing factor α = 1/m, m the cluster's event mass decaying with ``position_tau_us``,
   so a young cluster is a running mean and an old one an exponential average over τ_pos):
   position x ← x_pred + α (e − x_pred); velocity: a first-order low-pass with ``velocity_tau_us``
   of the position's motion (x − x_prev)/dt, in bilinear form, v ← v + (dt / (τ_v + dt/2))
   ((x − x_prev)/dt − v), which is v ← v + w α (e − x_pred) / (τ_v + dt/2), weighted by the maturity
   w = 1 − e^(−age/τ_pos) (a new cluster's mean moves to its events, not with them); second moments
   about the new position by the same α. Position and velocity form an α-β loop with natural
   frequency 1/sqrt(τ_pos τ_v) and damping ½ sqrt(τ_v / τ_pos), independent of the event rate:
   critically damped at the defaults (τ_v = 4 τ_pos); a sudden start settles to 1 px and 5 % in
   about 0.3 s (``tests/pipeline/test_tracker.py``). With the velocity in the prediction the position does
   not lag a constant-velocity target. The support (an event mass decaying with ``support_tau_us``,
   jAER's "mass") gains 1.
3. *Seed*: an event no cluster claims starts a cluster (isotropic, ``initial_radius_px``) in a free
   slot; with every slot live it is dropped.
4. *Merge*: the updated cluster merges with every live cluster it overlaps (the centre of one inside
   the other's claim ellipse), unless both are supported, both move faster than
   ``heading_min_speed_px_s`` and their headings differ by more than ``merge_max_velocity_angle_deg``.
   Means and moments weighted by the position masses, supports summed; the more supported keeps its id.
5. *Expire*: a cluster whose support has decayed below ``expire_support`` is gone (its slot freed).

Shape: half-extents a ≥ b are sqrt(3 λ) of the moments' eigenvalues (the half-length of a uniform
bar of the same variance), clamped to [``min_radius_px``, ``max_radius_px``]. Orientation: the major
axis, made continuous event by event (it keeps the side nearest its previous direction), and pointed
along the velocity when the cluster moves faster than ``heading_min_speed_px_s`` and its axis lies
within 60° of the velocity's line. So for a target moving along its long axis it is the heading,
like the AVF's (P2 → P1 points to the front); for one moving across its long axis (a bar swept
sideways) the end is kept by continuity from the cluster's birth, and the π ambiguity stays.

Tracked cluster: the most supported *eligible* cluster — supported (support ≥ ``support_threshold``)
and at least ``tracked_min_age_taus`` × ``position_tau_us`` old — kept while it stays supported unless
another eligible one's support exceeds its own ``switch_ratio`` times; ids follow merges. The age is
there because a young cluster's centre is the mean of its first events only: at a sudden start those of
the edge that fires first (the two-tone top's trailing edge, 18.6 px behind its centre), not the
average over τ_pos of the whole object's events that s_d holds (``TrackerConfig``).

Features of the tracked cluster: centre M (px), orientation θ, P1 = M + a (cos θ, sin θ),
P2 = M − a (cos θ, sin θ), V1 = M + R90 (P1 − M), V2 = M − R90 (P1 − M): the construction of
:func:`~evservo.pipeline.features.avf_from_points` (computed in the report kernel; a test checks they
agree). The axis length |P1 − P2| = 2a is the length of a uniform bar with the cluster's variance
along its major axis (√2 L for a two-tone top of length L, whose events lie on three lines across it).
The centre is the centroid of the object's events, not the AVF's M (the midpoint of its two transition
medians, a quarter length behind the centre on a two-tone top): capture s_d with the tracker itself.

Packets: the state is a function of the event sequence only (nothing is done at packet ends but
reading it: positions extrapolated and supports decayed to ``t_end_us``), so results do not depend
on where the stream is cut. Events must come in time order across packets.

Limits (as jAER's): a cluster never splits, so objects that appear together closer than about two
claim radii stay one cluster; the claim ellipse (2 × the extents) takes in noise around the object,
and where uniform noise dominates it, the extents grow to ``max_radius_px`` (feed filtered events);
when events stop (a target that stops, or leaves the view) the centre runs on by about v·τ_pos and
the velocity decays over τ_v; at a low event rate, whole edges firing in the same µs (a synthetic
object on the diagonal) pull the centre back and forth, by 1.4 px for a 24 px object at 80 px/s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..axis import elongation
from ..events import EVENT_DTYPE, SensorSize, validate_events
from . import _tracker_kernels as K
from ._tracker_loop import report, track_packet
from .features import AVF, avf_from_points
from .tracker_config import TrackerConfig

TRACKER_CLUSTER_DTYPE = np.dtype(
    [
        ("id", "<i8"),
        ("x", "<f8"),
        ("y", "<f8"),
        ("vx", "<f8"),
        ("vy", "<f8"),
        ("half_length_px", "<f8"),
        ("half_width_px", "<f8"),
        ("orientation_rad", "<f8"),
        ("support", "<f8"),
        ("age_us", "<i8"),
        ("n_events", "<i8"),
        ("supported", "?"),
    ]
)
"""A live tracker cluster at the report time: id; centre x, y (px); velocity vx, vy (px/s);
half-extents along and across the major axis (px); orientation of the major axis (rad, image
frame, atan2(dy, dx)); support (events, decayed to the report time); age since birth (µs);
events absorbed (merges add); supported (support ≥ threshold)."""


def kernel_parameters(cfg: TrackerConfig) -> np.ndarray:
    """The configuration in the kernel's units (µs, s, px², (px/s)², a cosine, masses in events)."""
    par = np.zeros(K.N_PAR, dtype=np.float64)
    par[K.TAU_POS_US], par[K.TAU_SUP_US] = cfg.position_tau_us, cfg.support_tau_us
    par[K.TAU_VEL_S] = cfg.velocity_tau_us * 1e-6
    par[K.THRESHOLD], par[K.EXPIRE] = cfg.support_threshold, cfg.expire_support
    # variances of a uniform bar of half-length r: r² / 3
    par[K.LAM0], par[K.LAM_MIN], par[K.LAM_MAX] = (
        r * r / 3.0 for r in (cfg.initial_radius_px, cfg.min_radius_px, cfg.max_radius_px)
    )
    par[K.CLAIM_SCALE2] = 3.0 * cfg.claim_scale**2  # claim semi-axis² = (claim_scale · sqrt(3 λ))²
    par[K.MIN_SPEED2] = cfg.heading_min_speed_px_s**2
    par[K.MERGE_COS] = math.cos(math.radians(cfg.merge_max_velocity_angle_deg))
    par[K.SWITCH_RATIO] = cfg.switch_ratio
    par[K.MIN_TRACKED_AGE_US] = cfg.tracked_min_age_taus * cfg.position_tau_us
    return par


def _frozen(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class TrackerResult:
    """What the tracker reports at ``t_us`` (µs), the end of a packet.

    ``clusters``: live clusters (:data:`TRACKER_CLUSTER_DTYPE`, sorted by id); ``tracked_id`` (−1
    none). Of the tracked cluster, None when none is tracked (none is supported and old enough):
    ``centre_px`` (2,) M;
    ``orientation_rad`` of P2 → P1 in (−π, π], image frame; ``velocity_px_s`` (2,);
    ``axis_length_px`` |P1 − P2|; ``points_px`` (4, 2) rows P1, P2, V1, V2 as (x, y), the AVF's
    construction; ``axis_confidence`` in [0, 1], how well the orientation is measured: the
    elongation 1 − λ_min/λ_max of the cluster's second moments (unclamped; :mod:`evservo.axis`).
    ``n_events``: events of this packet.
    """

    t_us: int
    clusters: np.ndarray
    tracked_id: int
    centre_px: np.ndarray | None
    orientation_rad: float | None
    velocity_px_s: np.ndarray | None
    axis_length_px: float | None
    points_px: np.ndarray | None
    n_events: int
    axis_confidence: float | None = None

    @property
    def feature_vector_px(self) -> np.ndarray | None:
        """s in pixels: (x1, y1, …, x4, y4) of P1, P2, V1, V2, or None."""
        return None if self.points_px is None else self.points_px.reshape(-1)

    def as_avf(self) -> AVF | None:
        """The tracked cluster's features as an :class:`AVF` (its transition counts are 0: none are used)."""
        if self.points_px is None:
            return None
        return avf_from_points(
            self.points_px[0], self.points_px[1], self.tracked_id, 0, 0, self.t_us, self.axis_confidence or 0.0
        )


class EventTracker:
    """Clusters that follow the events of moving objects, fed packet by packet in time order."""

    def __init__(self, config: TrackerConfig | None, sensor_size: SensorSize) -> None:
        """``config`` (None: the defaults) and the sensor's ``sensor_size``, always passed explicitly."""
        if not isinstance(sensor_size, SensorSize):
            raise ValueError(f"EventTracker needs sensor_size as an evservo.events.SensorSize, got {sensor_size!r}")
        self._config = TrackerConfig() if config is None else config
        if not isinstance(self._config, TrackerConfig):
            raise ValueError(f"EventTracker needs a TrackerConfig, got {type(self._config).__name__}")
        self.sensor_size = sensor_size
        self._par = kernel_parameters(self._config)
        n = self._config.max_clusters
        self._ids = np.full(n, -1, dtype=np.int64)
        self._fs = np.zeros((n, K.N_FLOAT), dtype=np.float64)
        self._ist = np.zeros((n, K.N_INT), dtype=np.int64)
        self._ctl = np.zeros(K.N_CTL, dtype=np.int64)
        self._ctl[K.TRACKED] = -1
        self._ctl[K.LAST_EVENT_T] = K.NO_EVENT_US
        self._clock = np.ones(2, dtype=np.float64)
        self._growth = K.growth_table(self._par)

    @property
    def config(self) -> TrackerConfig:
        return self._config

    @property
    def next_id(self) -> int:
        """The id the next new cluster will get (ids increase and are never reused)."""
        return int(self._ctl[K.NEXT_ID])

    def reset(self) -> None:
        """Forget every cluster and the clock; ids go on increasing."""
        self._ids.fill(-1)
        self._ctl[K.T_REF] = 0
        self._ctl[K.TRACKED] = -1
        self._ctl[K.LAST_EVENT_T] = K.NO_EVENT_US

    def process(self, events: np.ndarray, t_end_us: int | None = None) -> TrackerResult:
        """Track one packet (EVENT_DTYPE, time-sorted, not before the previous packet's events).

        ``t_end_us`` (µs, >= the last event so far): the time the report refers to; default the last
        event's time (0 before any event). Reporting changes nothing in the state.
        """
        if not isinstance(events, np.ndarray) or events.dtype != EVENT_DTYPE or events.ndim != 1:
            validate_events(events, self.sensor_size)  # raises the project's dtype and shape message
        n = int(events.shape[0])
        newest = int(events["t"][-1]) if n else int(self._ctl[K.LAST_EVENT_T])
        if t_end_us is None:
            t_end = newest if newest > K.NO_EVENT_US else 0
        else:
            t_end = int(t_end_us)
            if t_end < newest:
                raise ValueError(f"t_end_us must be >= the last event time so far ({newest} µs), got {t_end}")
        if n:
            error, i = track_packet(
                events,
                self.sensor_size.width,
                self.sensor_size.height,
                self._ids,
                self._fs,
                self._ist,
                self._ctl,
                self._clock,
                self._growth,
                self._par,
            )
            if error:
                self._raise_bad_event(events, error, i)
        return self._report(t_end, n)

    def _raise_bad_event(self, events: np.ndarray, error: int, i: int) -> None:
        if error == 2:
            before = int(events["t"][i - 1]) if i else int(self._ctl[K.LAST_EVENT_T])
            raise ValueError(
                f"EventTracker: event {i} at t={int(events['t'][i])} µs comes before the event preceding "
                f"it ({before} µs); feed packets in time order, or call reset() to start a new stream"
            )
        validate_events(events, self.sensor_size)  # names the coordinate out of range
        raise AssertionError("unreachable")

    def _report(self, t_us: int, n_events: int) -> TrackerResult:
        out = np.empty(self._config.max_clusters, dtype=TRACKER_CLUSTER_DTYPE)
        features = np.empty(17, dtype=np.float64)
        n, tracked_id = report(
            self._ids, self._fs, self._ist, self._ctl, self._clock, self._par, np.int64(t_us), out, features
        )
        clusters = _frozen(out)[:n]
        if tracked_id < 0:
            return TrackerResult(t_us, clusters, -1, None, None, None, None, None, n_events)
        _frozen(features)  # the views below are read-only too
        return TrackerResult(
            t_us,
            clusters,
            int(tracked_id),
            features[0:2],
            float(features[2]),
            features[4:6],
            float(features[3]),
            features[6:14].reshape(4, 2),
            n_events,
            elongation(float(features[14]), float(features[15]), float(features[16])),
        )
