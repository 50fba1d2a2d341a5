"""Parameters of the event-by-event cluster tracker (:mod:`evservo.pipeline.tracker`).

Defaults marked *jAER* are those of jAER's ``RectangularClusterTracker`` (SensorsINI/jaer,
``net.sf.jaer.eventprocessing.tracking``), the tracker of Litzenberger et al. 2006 and of the
DVS128 robot goalie (Delbruck & Lichtsteiner 2007); its sizes are fractions of the chip's
largest dimension, given here in pixels of a 128 × 128 DVS128. Defaults marked *assumption*
are ours; the reason is given beside each. Every check raises ``ValueError`` naming the
field and its allowed range.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np


@dataclass(frozen=True)
class TrackerConfig:
    """How events move clusters, when clusters are supported, expire, merge and are tracked.

    Sizes in pixels of the event image, times in µs, speeds in px/s, angles in degrees.

    - ``max_clusters`` = 10: live clusters at most; an event no cluster claims while all
      are live is dropped (jAER ``maxNumClusters`` 10, and its behaviour when full).
    - ``initial_radius_px`` = 12.8: half-extent of a new cluster, both axes (jAER
      ``clusterSize`` 0.1 × 128 px).
    - ``min_radius_px`` = 3.2, ``max_radius_px`` = 51.2: bounds of a cluster's half-extents
      (jAER ``maxSizeScaleRatio`` 4: the initial radius / 4 and × 4).
    - ``claim_scale`` = 2.0: an event is claimed by a cluster when it lies inside the cluster's
      ellipse scaled by this (jAER ``surround`` 2, the region whose events pull a cluster).
    - ``position_tau_us`` = 25 000: time constant of the event mass that weights the position
      and shape (mixing factor 1 / mass, so a young cluster is a running mean). *Assumption*:
      noise against response; with ``velocity_tau_us`` = 4 × this the position/velocity loop is
      critically damped and a sudden start settles in about 0.3 s (see ``tracker.py``). Measured on
      the simulator's DVS stream of the robot crossing under the still arm: at 125 px/s (0.6 m/s)
      the centre jitters by 0.36 px (std) and the speed by 8 %; at 42 px/s (0.2 m/s), where the top's
      three edges fire in turn, 1.6 px and 38 %; 50 000 / 200 000 µs gives 0.8 px and 10 % there but
      settles half as fast. jAER mixes by a fixed factor per event (``locationMixingFactor`` 0.05).
    - ``velocity_tau_us`` = 100 000: low-pass of the velocity (jAER ``velocityTauMs`` 100).
    - ``support_tau_us`` = 10 000: decay of the support, an event mass (jAER
      ``clusterMassDecayTauUs`` 10 000).
    - ``support_threshold`` = 10.0: a cluster is *supported* (jAER "visible") while its support
      is at least this (jAER ``thresholdMassForVisibleCluster`` 10), events.
    - ``expire_support`` = 0.5: a cluster expires once its support falls below this, events.
      *Assumption*: a lone seed (support 1) then lives τ·ln 2 ≈ 6.9 ms; jAER prunes below the
      visibility mass once a cluster has lived one decay time.
    - ``heading_min_speed_px_s`` = 20.0: above this speed the velocity picks which end of the
      major axis is the front, and gates merges. *Assumption*: well above the tracker's speed
      noise on a still blob, well below the target's 60–200 px/s (0.3–1 m/s seen from 0.54 m).
    - ``merge_max_velocity_angle_deg`` = 60.0: touching clusters whose velocities differ by more
      than this do not merge (jAER ``velAngDiffDegToNotMerge`` 60).
    - ``switch_ratio`` = 1.5: another supported cluster becomes the tracked one only when its
      support exceeds the tracked one's by this factor. *Assumption* (jAER tracks every
      cluster): larger than the ±10–20 % support fluctuation of two equal objects.
    - ``tracked_min_age_taus`` = 1.0: a supported cluster becomes the tracked one (whose features the
      tracker reports: stage 2's source) only once it has lived this many ``position_tau_us``, in
      position time constants (1.0: 25 ms at the defaults). While young its centre is the plain mean
      of its events since birth (mixing 1 / m); once old, the exponential average over τ_pos of the
      object's events, the estimator the tracker's s_d was captured with (``assets/capture_sd.py``: a
      cluster most of a second old). At a sudden start a cluster's first events are those of the edge
      whose pixels cross threshold first (the dark side of a high-contrast edge): measured in the
      simulator (5 m/s², arm still), the two-tone top's first supported cluster is 16 ON events in one
      pixel column on its trailing edge, 18.6 px behind the top's centre and 12.6 px behind s_d, the
      textured top's 4.7 px behind s_d; servoed on, the first command went backwards. The tracked
      cluster keeps being tracked through merges, whatever the age of the cluster that keeps its id.
      *Assumption*: one time constant, at which the events of its birth weigh e⁻¹ of the newest. It
      cannot make a centre a position before the object has moved about half a pixel (until then an
      edge's events follow the sub-pixel phase of its pixels, not its contrast): measured, at the
      tracked age the two-tone top's centre is 1.5–3 px ahead of s_d at 5 m/s² but still 3.1 px behind
      it at 2 m/s², the textured top's 1.4 px behind it at 5 m/s² (``docs/results.md``). 0 is the old
      rule (jAER's): tracked from the event that makes it supported.
    """

    max_clusters: int = 10
    initial_radius_px: float = 12.8
    min_radius_px: float = 3.2
    max_radius_px: float = 51.2
    claim_scale: float = 2.0
    position_tau_us: int = 25_000
    velocity_tau_us: int = 100_000
    support_tau_us: int = 10_000
    support_threshold: float = 10.0
    expire_support: float = 0.5
    heading_min_speed_px_s: float = 20.0
    merge_max_velocity_angle_deg: float = 60.0
    switch_ratio: float = 1.5
    tracked_min_age_taus: float = 1.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            number = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)
            if not number or not math.isfinite(value):
                raise ValueError(f"TrackerConfig.{f.name} must be a finite number, got {value!r}")
        _integer_in("max_clusters", self.max_clusters, 1, 256)
        _real_in("min_radius_px", self.min_radius_px, 0.5, 1000.0)
        _real_in("max_radius_px", self.max_radius_px, self.min_radius_px, 1000.0, "min_radius_px")
        _real_in(
            "initial_radius_px",
            self.initial_radius_px,
            self.min_radius_px,
            self.max_radius_px,
            "min_radius_px",
            "max_radius_px",
        )
        _real_in("claim_scale", self.claim_scale, 1.0, 10.0)
        for name in ("position_tau_us", "velocity_tau_us", "support_tau_us"):
            _integer_in(name, getattr(self, name), 1, 60_000_000)
        _real_in("support_threshold", self.support_threshold, 1.0, 1e6)
        if not 0.0 < self.expire_support < self.support_threshold:
            raise ValueError(
                f"TrackerConfig.expire_support must be in (0, support_threshold = "
                f"{self.support_threshold}) events, got {self.expire_support!r}"
            )
        _real_in("heading_min_speed_px_s", self.heading_min_speed_px_s, 0.0, 1e6)
        _real_in("merge_max_velocity_angle_deg", self.merge_max_velocity_angle_deg, 0.0, 180.0)
        _real_in("switch_ratio", self.switch_ratio, 1.0, 1e3)
        _real_in("tracked_min_age_taus", self.tracked_min_age_taus, 0.0, 100.0)


def _integer_in(name: str, value, lo: int, hi: int) -> None:
    if not isinstance(value, (int, np.integer)) or not lo <= value <= hi:
        raise ValueError(f"TrackerConfig.{name} must be a whole number in {lo}..{hi}, got {value!r}")


def _real_in(name: str, value: float, lo: float, hi: float, lo_name: str = "", hi_name: str = "") -> None:
    if not lo <= value <= hi:
        lo_text = f"{lo_name} = {lo}" if lo_name else f"{lo}"
        hi_text = f"{hi_name} = {hi}" if hi_name else f"{hi}"
        raise ValueError(f"TrackerConfig.{name} must be in [{lo_text}, {hi_text}], got {value!r}")
