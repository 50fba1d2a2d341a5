"""The timeline: the last :data:`SPAN_S` seconds of what the runner published, a cursor over them, markers.

:class:`Timeline` takes every :class:`~evservo_app.logic.runner.Published` record the runner publishes
(:meth:`~evservo_app.logic.runner.SimRunner.add_listener`, in the sim thread) and keeps one entry per
step: the record itself, with both arms' snapshots and display windows in a race. It is built on the
published records only, never on the loop, so it works the same whichever process steps the loop, for
the simulation, a race and a replayed recording alike.

What an entry holds, and its cost. The snapshots are the core's own immutable records (arrays are
copies the loop made for them), so an entry shares everything with the runner's record and the next
step's window; what it adds is the step's own pipeline result and figures. The one large part that
would repeat is the cluster list (all the live clusters of the packet, ~100 noise clusters on a sudden
start, 61 B each): the timeline keeps only the fields the panels draw (:data:`COMPACT_CLUSTER_DTYPE`,
21 B). Measured on the sudden start by walking the kept objects (``tests/app/test_timeline.py`` checks
the bound): ~11 kB a step as published, ~6 kB kept, so 10 s of 1 ms steps ≈ 60 MB for one arm and ≈ 130 MB
for a race, plus the frame camera's images, shared by reference between the steps of one frame
(320 × 240 × 3 B = 230 kB a frame; 30 frames/s ≈ 69 MB per 10 s for an arm that renders them). The app
with a race (event tracker vs frame camera) ran at 400 MiB RSS before its first step and levelled at
662 MiB once the timeline held its 10 s (10,000 steps; flat from there).

A run going back in time (a reset, a repeat, a seek back in a recording), a new loop (``generation``) or
a change between simulation and replay starts the timeline afresh. :class:`Cursor` is the GUI's time
cursor: live (the newest step) or a sim time, and what the panels and the 3D view show
(:meth:`Cursor.shown`): the entry at or before it, with the runner's own pace and play state.
"""

from __future__ import annotations

import bisect
import collections
import dataclasses
import functools
import threading
from dataclasses import replace

import numpy as np

from evservo.runs.run import motion_onset_s

from .markers import ONSET, ArmMarkers, Marker
from .runner import Published

SPAN_S = 10.0
"""Sim seconds the timeline keeps (issue 21 item 3: the last 10 s)."""
TOLERANCE_S = 1e-9
"""Two sim times closer than this are the same step (float sums of a 1 ms step)."""
COMPACT_CLUSTER_DTYPE = np.dtype([("id", "<i4"), ("cls", "u1"), ("x", "<f8"), ("y", "<f8")])
"""The cluster fields the panels draw (:func:`evservo_app.logic.view.view_of`): id, class, centre (px)."""
ENTRY_OVERHEAD_B = 4500
"""Python objects of one kept step beyond its arrays' bytes (B; measured on the sudden start: the snapshot,
its dicts and small arrays' headers, the record and the window tuple)."""


def compact_result(result):
    """``result`` (a :class:`~evservo.pipeline.PipelineResult`) with its clusters cut to
    :data:`COMPACT_CLUSTER_DTYPE` (a new result; None and already compact ones pass as they are)."""
    clusters = getattr(result, "clusters", None)
    names = getattr(getattr(clusters, "dtype", None), "names", None)
    if result is None or names is None or clusters.dtype == COMPACT_CLUSTER_DTYPE:
        return result
    if not set(COMPACT_CLUSTER_DTYPE.names) <= set(names):
        return result
    small = np.empty(len(clusters), COMPACT_CLUSTER_DTYPE)
    for name in COMPACT_CLUSTER_DTYPE.names:
        small[name] = clusters[name]
    return copy_with(result, clusters=small)


def copy_with(obj, **changes):
    """``dataclasses.replace(obj, **changes)`` for the frozen records the timeline keeps (the snapshots, the
    pipeline result, :class:`Published`, the race's state), at a fraction of its cost: a new instance whose
    fields are ``obj``'s own but ``changes``, set directly instead of through ``__init__``. Only where that is
    the same thing: a dataclass with no ``__post_init__``, no ``__slots__`` and no init-less or init-only
    field (anything else goes through ``replace``). What ``obj`` caches beside its fields (a
    ``cached_property``) is not carried over. The timeline makes three a step, in the sim thread."""
    cls = type(obj)
    plain = _plain_fields(cls)
    if plain is None:
        return replace(obj, **changes)
    names, known = plain
    if not known.issuperset(changes):
        raise TypeError(f"{cls.__name__} has no field(s) {sorted(set(changes) - known)}")
    old = obj.__dict__
    new = object.__new__(cls)
    if len(old) == len(names):  # nothing but its fields
        new.__dict__.update(old)
    else:
        new.__dict__.update({name: old[name] for name in names})
    new.__dict__.update(changes)
    return new


@functools.cache
def _plain_fields(cls) -> tuple[tuple[str, ...], frozenset[str]] | None:
    """The field names of a dataclass that :func:`copy_with` may copy directly (in order, and as a set to
    check a change against without building one per call), or None."""
    if not dataclasses.is_dataclass(cls) or hasattr(cls, "__post_init__") or "__slots__" in vars(cls):
        return None
    fields = dataclasses.fields(cls)
    if len(fields) != len(cls.__dataclass_fields__) or not all(f.init for f in fields):
        return None  # InitVar / ClassVar pseudo-fields, or a field __init__ does not set
    names = tuple(f.name for f in fields)
    return names, frozenset(names)


class _Compactor:
    """Compacts each pipeline result once: the next steps' windows hold the same results again."""

    def __init__(self) -> None:
        self._done: dict[int, tuple[object, object]] = {}  # id(original) → (original, compact)
        self._last: tuple[tuple, tuple | None] = ((), ())  # the last window and its compact results

    def clear(self) -> None:
        self._done.clear()
        self._last = ((), ())

    def snapshot_and_window(self, snap, window: tuple) -> tuple[object, tuple]:
        """``snap`` with its pipeline result compacted, and the window's results compacted: each result
        once, the snapshot's the same compact object as the window's last."""
        done = self._done
        out = self._window_out(window)
        result = getattr(snap, "pipeline_result", None)
        if result is not None:
            compact = self._compacted(result)
            if hasattr(snap, "__dataclass_fields__"):
                snap = copy_with(snap, pipeline_result=compact)
        if len(done) > 2 * len(window) + 8:  # forget what left the window: its originals stay alive while kept
            kept = {id(r) for r in window} | {id(result)}
            self._done = {k: pair for k, pair in done.items() if k in kept}
        return snap, out

    def _window_out(self, window: tuple) -> tuple:
        """The window's compact results. The runner's window slides (results appended at its end, the
        oldest dropped at its start: evservo_app.logic.view.DisplayWindow), so when this window starts
        inside the last one and holds its end, the overlap's compact results are the last ones'."""
        prev, prev_out = self._last
        k = self._start_in(prev, window)
        if k is not None:
            overlap = len(prev) - k
            if overlap <= len(window) and window[overlap - 1] is prev[-1]:
                out = prev_out[k:] + tuple(self._compacted(r) for r in window[overlap:])
                self._last = (window, out)
                return out
        out = tuple(self._compacted(r) for r in window)
        self._last = (window, out)
        return out

    @staticmethod
    def _start_in(prev: tuple, window: tuple) -> int | None:
        """The index in ``prev`` of ``window``'s first result (by identity), or None."""
        if not prev or not window:
            return None
        first = window[0]
        for k, r in enumerate(prev):  # the window's start moves a few results a step: found early
            if r is first:
                return k
        return None

    def _compacted(self, r):
        pair = self._done.get(id(r))
        if pair is None or pair[0] is not r:  # new (an id seen before belongs to an object gone since)
            pair = self._done[id(r)] = (r, compact_result(r))
        return pair[1]


def _array_bytes(obj) -> int:
    """The bytes of ``obj``'s array fields but its frame camera image (counted once per frame)."""
    names = _field_names(type(obj))
    if not names:
        return 0
    d = getattr(obj, "__dict__", None)
    values = (getattr(obj, name) for name in names) if d is None else (d[name] for name in names)
    return sum(v.nbytes for v in values if isinstance(v, np.ndarray))


@functools.cache
def _field_names(cls) -> tuple[str, ...]:
    """A dataclass's field names but ``rgb``; () for anything else."""
    return tuple(name for name in getattr(cls, "__dataclass_fields__", ()) if name != "rgb")


class Timeline:
    """The last ``span_s`` seconds of published records, one entry per step (module docstring).

    :meth:`add` is called by the sim thread, everything else by the GUI thread; a lock keeps them apart."""

    def __init__(self, span_s: float = SPAN_S) -> None:
        if not span_s > 0:
            raise ValueError(f"span_s must be > 0 s, got {span_s!r}")
        self.span_s = float(span_s)
        self._lock = threading.Lock()
        self._a, self._b = _Compactor(), _Compactor()
        self._entries: collections.deque[Published] = collections.deque()
        self._times: collections.deque[float] = collections.deque()
        self._rows: collections.deque[tuple[float, float, int]] = collections.deque()  # (t, error px, stage)
        self._bytes: collections.deque[int] = collections.deque()
        self._key: tuple | None = None
        self._markers: list[Marker] = []
        self._arms: dict[str, ArmMarkers] = {}
        self._frames: dict[int, list] = {}  # id(image) → [image, entries holding it]: each frame's bytes once
        self._entry_total = 0
        self._frame_total = 0
        self.cleared = 0  # how many times it started afresh

    # ----------------------------------------------------------- sim thread
    def add(self, pub: Published) -> None:
        """Keep ``pub`` as the entry of its step (the same step again: the newer record replaces it)."""
        snap = pub.snapshot
        t = float(getattr(snap, "sim_time_s", 0.0))
        key = (pub.generation, type(snap).__name__, pub.race is not None)
        with self._lock:
            if key != self._key or (self._times and t < self._times[-1] - TOLERANCE_S):
                self._clear()
                self._key = key
            entry = self._compact(pub)
            if self._times and abs(t - self._times[-1]) <= TOLERANCE_S:
                self._entries[-1] = entry  # a command while paused: the settings or s_d changed, not the step
                return
            if not self._arms:
                self._start_markers(pub)
            self._markers.extend(self._new_markers(pub))
            self._entries.append(entry)
            self._times.append(t)
            err = getattr(snap, "error_px", None)
            stage = getattr(snap, "stage", None)
            self._rows.append((t, float(err) if err is not None else np.nan, int(stage) if stage is not None else 0))
            size = self._entry_bytes(entry)
            self._bytes.append(size)
            self._entry_total += size
            self._evict(t)

    def _compact(self, pub: Published) -> Published:
        snap, window = self._a.snapshot_and_window(pub.snapshot, pub.window)
        race = pub.race
        if race is not None and hasattr(race, "b_snapshot"):
            b_snap, b_window = self._b.snapshot_and_window(race.b_snapshot, race.b_window)
            race = copy_with(race, b_snapshot=b_snap, b_window=b_window)
        return copy_with(pub, snapshot=snap, window=window, race=race)

    @staticmethod
    def _snapshots(entry: Published) -> list:
        return [entry.snapshot] + ([entry.race.b_snapshot] if entry.race is not None else [])

    def _entry_bytes(self, entry: Published) -> int:
        """The entry's own bytes (estimated: its arrays and :data:`ENTRY_OVERHEAD_B` per arm); each frame
        camera image is counted once in ``_frame_total``, however many steps hold it."""
        size = 0
        for snap in self._snapshots(entry):
            size += ENTRY_OVERHEAD_B + _array_bytes(snap) + _array_bytes(getattr(snap, "pipeline_result", None))
            rgb = getattr(snap, "rgb", None)
            if rgb is not None:
                held = self._frames.setdefault(id(rgb), [rgb, 0])
                if held[1] == 0:
                    self._frame_total += rgb.nbytes
                held[1] += 1
        return size

    @property
    def bytes_kept(self) -> int:
        """An estimate of the memory the kept entries hold beyond the runner's own record (B)."""
        return self._entry_total + self._frame_total

    def _evict(self, t_newest: float) -> None:
        while self._times and self._times[0] <= t_newest - self.span_s + TOLERANCE_S:
            self._times.popleft()
            old = self._entries.popleft()
            self._rows.popleft()
            self._entry_total -= self._bytes.popleft()
            for snap in self._snapshots(old):
                rgb = getattr(snap, "rgb", None)
                held = self._frames.get(id(rgb)) if rgb is not None else None
                if held is not None:
                    held[1] -= 1
                    if held[1] <= 0:
                        del self._frames[id(rgb)]
                        self._frame_total -= rgb.nbytes
        oldest = self._times[0] if self._times else t_newest
        self._markers = [m for m in self._markers if m.t_s >= oldest - TOLERANCE_S]

    def _clear(self) -> None:
        self._entries.clear()
        self._times.clear()
        self._rows.clear()
        self._bytes.clear()
        self._markers = []
        self._arms = {}
        self._frames = {}
        self._a.clear()
        self._b.clear()
        self._entry_total = self._frame_total = 0
        self.cleared += 1

    def _start_markers(self, pub: Published) -> None:
        race = pub.race
        scenario = pub.scenario_obj
        target = int(getattr(scenario, "target_robot", 0) or 0)
        if race is not None:
            onset = race.onset_s
            self._arms = {arm: ArmMarkers(arm, onset, target, own_first=False) for arm in "AB"}
        else:
            onset = None
            if scenario is not None and hasattr(getattr(scenario, "target", None), "motion_onset_s"):
                onset = motion_onset_s(scenario, pub.settings)
            self._arms = {"": ArmMarkers(None, onset, target)}
        self._onset_s = onset
        self._onset_marked = False

    def _new_markers(self, pub: Published) -> list[Marker]:
        snap, race = pub.snapshot, pub.race
        t = float(snap.sim_time_s)
        out: list[Marker] = []
        if self._onset_s is not None and not self._onset_marked and t >= self._onset_s - TOLERANCE_S:
            self._onset_marked = True
            out.append(Marker(self._onset_s, ONSET, None, "onset: the target starts"))
        if race is None:
            return out + self._arms[""].add(snap)
        for i, (arm, arm_snap) in enumerate((("A", snap), ("B", race.b_snapshot))):
            marks = self._arms[arm]
            out += marks.add(arm_snap)
            first = race.first_s[i]
            if marks.first_t_s is None and first is not None and race.onset_s is not None:
                marks.first_t_s = race.onset_s + first
                out.append(marks.first_marker(marks.first_t_s))
        return out

    # ------------------------------------------------------------ GUI thread
    def __len__(self) -> int:
        return len(self._times)

    @property
    def span(self) -> tuple[float, float] | None:
        """(oldest, newest) sim time kept (s), or None when empty."""
        with self._lock:
            return (self._times[0], self._times[-1]) if self._times else None

    def markers(self) -> tuple[Marker, ...]:
        """The markers within the kept span, in time order."""
        with self._lock:
            return tuple(sorted(self._markers, key=lambda m: (m.t_s, m.kind, m.arm or "")))

    def times(self) -> np.ndarray:
        """Every kept step's sim time (s), oldest first."""
        with self._lock:
            return np.fromiter(self._times, float, len(self._times))

    def _index(self, t_s: float) -> int:
        i = bisect.bisect_right(self._times, t_s + TOLERANCE_S) - 1
        return max(0, i)

    def at(self, t_s: float) -> Published | None:
        """The entry of the step at or before ``t_s`` (the oldest one before the span); None when empty."""
        with self._lock:
            if not self._times:
                return None
            return self._entries[self._index(t_s)]

    def neighbour(self, t_s: float, delta_s: float) -> float | None:
        """The sim time of the step a cursor at ``t_s`` moved by ``delta_s`` lands on: the step at or before
        ``t_s + delta_s`` within the span, and at least the next (or previous) step when ``delta_s`` is not
        0; None when that is past the newest step (or the timeline is empty)."""
        with self._lock:
            if not self._times:
                return None
            target = t_s + delta_s
            if delta_s > 0 and target > self._times[-1] + TOLERANCE_S:
                return None
            here, i = self._index(t_s), self._index(target)
            if delta_s > 0 and i <= here:
                i = here + 1
            elif delta_s < 0 and i >= here and self._times[here] >= t_s - TOLERANCE_S:
                i = here - 1
            return self._times[min(max(i, 0), len(self._times) - 1)]

    def error_rows(self, up_to_s: float | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(t s, image error px, stage) of every kept step up to ``up_to_s`` (None: all)."""
        with self._lock:
            rows = list(self._rows)
        if up_to_s is not None:
            rows = rows[: bisect.bisect_right([r[0] for r in rows], up_to_s + TOLERANCE_S)]
        if not rows:
            return np.zeros(0), np.zeros(0), np.zeros(0, int)
        a = np.array(rows, dtype=float)
        return a[:, 0], a[:, 1], a[:, 2].astype(int)


class Cursor:
    """The time cursor every panel and the 3D view share: live (None) or a sim time (s) on ``timeline``."""

    def __init__(self, timeline: Timeline) -> None:
        self.timeline = timeline
        self.t_s: float | None = None
        self._epoch = timeline.cleared  # the timeline's run the cursor's time belongs to
        self._lock = threading.Lock()

    @property
    def live(self) -> bool:
        return self.t_s is None

    def go_live(self) -> None:
        with self._lock:
            self.t_s = None

    def seek(self, t_s: object) -> float:
        """Put the cursor on the step at or before ``t_s`` (s, within the kept span; a ``ValueError``
        naming the span otherwise) and return that step's time."""
        span = self.timeline.span
        if span is None:
            raise ValueError("the timeline is empty: nothing has been stepped since the start or the last reset")
        try:
            t = float(t_s)  # type: ignore[arg-type]
        except (TypeError, ValueError):
            t = np.nan
        lo, hi = span
        if isinstance(t_s, bool) or not lo - TOLERANCE_S <= t <= hi + TOLERANCE_S:
            raise ValueError(f"the timeline holds sim time {lo:.4f} s to {hi:.4f} s; got {t_s!r}")
        entry = self.timeline.at(t)
        with self._lock:
            self.t_s = float(entry.snapshot.sim_time_s)
            self._epoch = self.timeline.cleared
        return self.t_s

    def step(self, delta_s: float, newest_s: float | None = None) -> float | None:
        """Move by ``delta_s`` (s) from the cursor (live: from the newest step); the new time, or None
        when that is past the newest step (the cursor is then live)."""
        span = self.timeline.span
        if span is None:
            self.go_live()
            return None
        start = self.t_s if self.t_s is not None else span[1]
        t = self.timeline.neighbour(start, float(delta_s))
        with self._lock:
            self.t_s = t
            self._epoch = self.timeline.cleared
        return t

    def shown(self, latest: Published) -> Published:
        """What the panels draw: ``latest`` when live, else the entry at the cursor with ``latest``'s play
        state, pace and error (the cursor falls back to live when the timeline started afresh since)."""
        t = self.t_s
        if t is None:
            return latest
        entry = self.timeline.at(t)
        if entry is None or entry.generation != latest.generation or self._epoch != self.timeline.cleared:
            self.go_live()  # a reset, a new loop or a seek back started the timeline afresh: its time is gone
            return latest
        span = self.timeline.span
        if span is not None and t < span[0] - TOLERANCE_S:  # evicted while the simulation ran on
            with self._lock:
                self.t_s = span[0]
        return replace(
            entry,
            playing=latest.playing,
            rtf=latest.rtf,
            capacity=latest.capacity,
            steps_per_s=latest.steps_per_s,
            error=latest.error,
            time_scale=latest.time_scale,
            steps=latest.steps,
        )
