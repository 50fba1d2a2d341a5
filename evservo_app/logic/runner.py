"""The simulation thread: steps the closed loop at real time and publishes snapshots.

Only this thread touches the loop object. Everything else talks to it through
:meth:`SimRunner.request_settings` (a dirty flag: the newest settings win and are
applied before the next step) and :meth:`SimRunner.submit` (a queue of commands run
between steps, in order). The latest snapshot is published as one immutable
:class:`Published` record, so a reader never sees half of an update.

An exception in a step or a command never ends the thread: it is logged with its
traceback, reported through ``on_error`` — an :data:`evservo_app.logic.notify.Notify`, called as
``on_error(client, title, body)``: the app turns it into a notification in the tab that asked
(``client``), or in every open tab when nobody did — and, for a failing step, pauses the simulation.
"""

from __future__ import annotations

import logging
import math
import queue
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

from .notify import Notify, describe
from .rates import RateMeter
from .view import AnySnapshot, DisplayWindow

if TYPE_CHECKING:
    from evservo.loop import LoopSettings, Scenario
    from evservo.pipeline import PipelineResult

    from ..race.loop import RaceState

log = logging.getLogger("evservo.app")


class Client(Protocol):
    """A browser tab as the plain logic passes it along: a viser ``ClientHandle`` (which it never imports);
    ``None`` where a client is optional means nobody asked, or every tab."""

    def add_notification(self, title: str, body: str, *, color: str, auto_close_seconds: float) -> object: ...


class LoopLike(Protocol):
    """What the runner needs of :class:`evservo.loop.ClosedLoop` (a RaceLoop and a ReplayLoop are ones too)."""

    snapshot: AnySnapshot
    settings: LoopSettings

    def step(self) -> AnySnapshot: ...
    def apply(self, settings: LoopSettings) -> None: ...
    def reset(self) -> AnySnapshot: ...


@dataclass(frozen=True)
class Published:
    """One consistent view of the simulation for the GUI thread.

    ``seq`` grows by one per published snapshot; ``rtf`` is sim seconds per wall
    second over the last ``RTF_WINDOW_S`` while playing (``None`` before there is a
    window); ``capacity`` is sim seconds per second spent inside ``step()`` (how fast
    the loop could run unpaced); ``steps_per_s`` is the step rate; ``window`` the pipeline
    results of the last display window (see :class:`evservo_app.logic.view.DisplayWindow`);
    ``scenario_obj`` the loop's scenario object (for the planned paths), if it has one;
    ``race`` the loop's :class:`evservo_app.race.loop.RaceState` in race mode (None otherwise);
    ``generation`` grows by one whenever a new loop replaces the old one (a scenario loaded, a
    rebuild), so the GUI knows to show that loop's settings; ``time_scale`` the chosen pace
    (× real time) that ``rtf`` is to be read against; ``steps`` the steps done since the runner started (0:
    the first step, which may compile the numba kernels, has not finished: the page says "warming up").
    """

    seq: int
    snapshot: AnySnapshot
    settings: LoopSettings
    scenario: str
    playing: bool
    rtf: float | None
    capacity: float | None
    steps_per_s: float | None
    error: str | None
    window: tuple[PipelineResult, ...] = ()
    scenario_obj: Scenario | None = None
    race: RaceState | None = None
    generation: int = 0
    time_scale: float = 1.0
    steps: int = 0


RTF_WINDOW_S = 2.0
MAX_LAG_S = 0.25
TIME_SCALE_RANGE = (0.05, 1.0)
"""The time scales the runner paces to (× real time): down to 1/20 for a sudden start a class can follow
(its first second over 20 s), up to real time. An assumption of what a demo needs; the loop's own speed
bounds what is reached (the achieved real-time factor is always shown beside it)."""


REPLAY_TIME_SCALE_RANGE = (0.05, 4.0)
"""The playback speeds of a recording (× real time): above real time too, up to 4× (a replay step is a 5 ms
packet through the pipeline alone, well under a millisecond here; an assumption the status line checks, as it
shows the pace reached)."""


def check_time_scale(value: object, scale_range: tuple[float, float] = TIME_SCALE_RANGE) -> float:
    """``value`` as a time scale (× real time) within ``scale_range`` (default :data:`TIME_SCALE_RANGE`; a
    recording's :data:`REPLAY_TIME_SCALE_RANGE`), or a ``ValueError`` saying the range."""
    lo, hi = scale_range
    try:
        scale = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        scale = math.nan
    if isinstance(value, bool) or not lo <= scale <= hi:
        raise ValueError(
            f"the time scale must be between {lo:g}× and {hi:g}× real time, got {value!r}; "
            "drag the slider or type a value in that range"
        )
    return scale


REPEAT_HOLD_S = 1.5
"""With ``repeat`` on, the scenario starts again this long after its ``duration_s``."""


class SimRunner:
    """Owns the loop and its thread.

    ``make_loop(scenario_name, settings_or_None)`` builds a loop; ``realtime=False``
    steps as fast as possible (benchmarks only). Thread-safe public methods:
    :meth:`request_settings`, :meth:`submit`, :meth:`play`, :meth:`pause`,
    :meth:`step_once`, :meth:`reset`, :meth:`set_scenario`, :attr:`published`.
    """

    def __init__(
        self,
        make_loop: Callable[[str], LoopLike],
        scenario: str,
        settings: LoopSettings,
        *,
        realtime: bool = True,
        on_error: Notify | None = None,
        start_playing: bool = True,
    ) -> None:
        self._make_loop = make_loop
        self._scenario = scenario
        self._loop = make_loop(scenario)
        self._settings = settings
        self._loop.apply(settings)
        self._realtime = realtime
        self._time_scale = 1.0
        self._on_error = on_error or (lambda client, title, body: None)
        self._commands: queue.Queue[tuple[str, Callable[[LoopLike], object], Client | None]] = queue.Queue()
        self._wake = threading.Event()
        self._pending_settings: LoopSettings | None = None
        self._pending_client: Client | None = None
        self._pending_lock = threading.Lock()
        self._playing = start_playing
        self._single_steps = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._seq = 0
        self._rates = RateMeter(RTF_WINDOW_S)
        self.steps_done = 0  # steps since the start (for measurements)
        self.resets = 0  # resets done since the start (Reset, a repeat, or a rebuild at reset)
        self.step_seconds = 0.0  # wall seconds spent inside step() since the start
        self._anchor: tuple[float, float] | None = None
        self._last_error: str | None = None
        self.repeat = False
        self._window = DisplayWindow()
        self._window_results: tuple[PipelineResult, ...] = ()
        self._parked: LoopLike | None = None  # the simulation, while a recording replays
        self._generation = 0
        self._rebuild_at_reset = False
        self._listeners: list[Callable[[Published], None]] = []
        self._listener_failed_t = -math.inf
        self.published = self._publish(self._loop.snapshot)

    # ----------------------------------------------------------- public, any thread
    def start(self) -> None:
        if self._thread is None:
            self._thread = threading.Thread(target=self._run, name="evservo-sim", daemon=True)
            self._thread.start()

    def stop(self, timeout_s: float = 5.0) -> None:
        self._stop.set()
        self._wake.set()
        if self._thread is not None:
            self._thread.join(timeout_s)
            self._thread = None

    @property
    def dt_s(self) -> float | None:
        """The loop's step length (s), when it says."""
        return getattr(self._loop, "dt_s", None)

    @property
    def duration_s(self) -> float | None:
        """The length (s, simulated) of the scenario the stepping loop runs, when it says (a replay does not)."""
        return getattr(getattr(self._loop, "scenario", None), "duration_s", None)

    @property
    def alive(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def request_settings(self, settings: LoopSettings, client: Client | None = None) -> None:
        """Ask for ``settings`` at the next step (a newer request replaces an older one); ``client`` is
        the tab that asked, told when they cannot be applied."""
        with self._pending_lock:
            self._pending_settings, self._pending_client = settings, client
        self._wake.set()

    def submit(self, what: str, fn: Callable[[LoopLike], object], client: Client | None = None) -> None:
        """Run ``fn(loop)`` in the sim thread before the next step; ``what`` names it in errors."""
        self._commands.put((what, fn, client))
        self._wake.set()

    def play(self) -> None:
        self.submit("play", lambda loop: self._set_playing(True))

    def pause(self) -> None:
        self.submit("pause", lambda loop: self._set_playing(False))

    def step_once(self) -> None:
        """Pause and advance exactly one step."""

        def one(loop):
            self._set_playing(False)
            self._single_steps += 1

        self.submit("step", one)

    def set_time_scale(self, scale: object, client: Client | None = None) -> None:
        """Pace the simulation at ``scale`` × real time from the next step (checked here, in the caller's
        thread: a ``ValueError`` naming the range, :data:`REPLAY_TIME_SCALE_RANGE` while a recording replays,
        :data:`TIME_SCALE_RANGE` otherwise). Back to the simulation, a speed above real time falls to 1×."""
        value = check_time_scale(scale, self.time_scale_range)

        def take(loop):
            if self._parked is None:  # the replay may have ended since the check
                value_now = check_time_scale(value)
            else:
                value_now = value
            self._time_scale = value_now
            self._anchor = None  # paced afresh from now
            self._rates.clear()

        self.submit(f"set the time scale to {value:g}×", take, client)

    @property
    def time_scale(self) -> float:
        """The chosen pace (× real time)."""
        return self._time_scale

    @property
    def time_scale_range(self) -> tuple[float, float]:
        """The paces :meth:`set_time_scale` takes now (× real time): a recording's while one replays."""
        return REPLAY_TIME_SCALE_RANGE if self.replaying else TIME_SCALE_RANGE

    def add_listener(self, listener: Callable[[Published], None]) -> None:
        """Call ``listener(published)`` in the sim thread with every record the runner publishes (each step's,
        and each command's while paused), in order: what a timeline keeps. An exception in it is logged, once
        a minute at most, and never stops the simulation."""
        self._listeners.append(listener)

    def reset(self, client: Client | None = None) -> None:
        self.submit("reset", lambda loop: self._reset(), client)

    def set_scenario(self, name: str, client: Client | None = None) -> None:
        self.submit(f"load scenario {name!r}", lambda loop: self._load(name), client)

    def rebuild(
        self, settings: LoopSettings | None = None, client: Client | None = None, name: str | None = None
    ) -> None:
        """Replace the loop now by a fresh ``make_loop(name)`` (default: the scenario in use) running
        ``settings`` (None: the settings in force; a new ``name`` without settings: its own)."""
        self.submit("build the new loop", lambda loop: self._rebuild(name, settings), client)

    def rebuild_at_reset(self) -> None:
        """Build a fresh loop (``make_loop`` again) at the next reset instead of resetting this one:
        for what a loop fixes when it is built (its scenario's sensors)."""

        def mark(loop):
            self._rebuild_at_reset = True

        self.submit("note the change for the next reset", mark)

    @property
    def replaying(self) -> bool:
        """Whether a recording replays instead of the simulation (the arm idle)."""
        return self._parked is not None

    def start_replay(
        self, make_replay: Callable[[AnySnapshot, LoopSettings], LoopLike], client: Client | None = None
    ) -> None:
        """Park the simulation (not stepped: the arm idles) and step ``make_replay(sim_snapshot, settings)``
        instead; a replay already running is replaced. Playing starts."""

        def swap(loop):
            sim = self._parked if self._parked is not None else self._loop
            replay = make_replay(sim.snapshot, self._settings)  # raises before anything changes
            if self._parked is not None and hasattr(self._loop, "close"):
                self._loop.close()
            self._parked, self._loop = sim, replay
            self._fresh_window()
            self._set_playing(True)

        self.submit("replay the recording", swap, client)

    def stop_replay(self, client: Client | None = None) -> None:
        """Back to the parked simulation, with the settings in force now."""
        self.submit("return to the simulation", lambda loop: self._end_replay(), client)

    def _end_replay(self) -> None:
        if self._parked is None:
            return
        replay, self._loop, self._parked = self._loop, self._parked, None
        if hasattr(replay, "close"):
            replay.close()
        self._loop.apply(self._settings)
        self._time_scale = min(self._time_scale, TIME_SCALE_RANGE[1])  # above real time is for recordings
        self._fresh_window()

    def _fresh_window(self) -> None:
        self._window.clear()
        self._window_results = ()
        self._anchor = None
        self._rates.clear()

    def run_steps(self, n: int) -> Published:
        """Synchronously step ``n`` times in the caller's thread (only when not started)."""
        if self.alive:
            raise RuntimeError("run_steps is for a runner whose thread is not started")
        for _ in range(n):
            self._drain()
            self._do_step()
        self._drain()
        return self.published

    # ------------------------------------------------------------ the sim thread
    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                self._drain()
                if self._playing or self._single_steps:
                    self._single_steps = max(0, self._single_steps - 1)
                    self._do_step()
                    self._repeat_when_over()
                    self._pace()
                else:
                    self._anchor = None
                    self._wake.wait(0.05)
                    self._wake.clear()
            except Exception as exc:  # never let the thread die
                self._report("Simulation thread error", exc, None)
                self._set_playing(False)
                self._stop.wait(0.1)

    def _drain(self) -> None:
        with self._pending_lock:
            pending, client = self._pending_settings, self._pending_client
            self._pending_settings = self._pending_client = None
        if pending is not None:
            try:
                self._loop.apply(pending)
                self._settings = pending
            except Exception as exc:
                self._report("Settings not applied", exc, client)
            else:
                if not self._playing:  # paused: show the new settings now, not at the next Play
                    self.published = self._publish(self._loop.snapshot)
        while True:
            try:
                what, fn, client = self._commands.get_nowait()
            except queue.Empty:
                break
            try:
                fn(self._loop)
            except Exception as exc:
                self._report(f"Could not {what}", exc, client)
            self.published = self._publish(self._loop.snapshot)

    def _do_step(self) -> None:
        t0 = time.perf_counter()
        try:
            snap = self._loop.step()
        except Exception as exc:
            self._report("Simulation step failed (paused; press Reset or Play)", exc, None)
            self._set_playing(False)
            self.published = self._publish(self._loop.snapshot)
            return
        t1 = time.perf_counter()
        self.steps_done += 1
        self.step_seconds += t1 - t0
        self._rates.add(t1, float(snap.sim_time_s), t1 - t0)
        self._window_results = self._window.add(getattr(snap, "pipeline_result", None), self._window_us())
        self.published = self._publish(snap)

    def _pace(self) -> None:
        if not self._realtime or getattr(self._loop, "paced_by_source", False):
            return  # a live source paces itself by its data (evservo_app.logic.live_source)
        now = time.perf_counter()
        sim = float(self.published.snapshot.sim_time_s)
        if self._anchor is None:
            self._anchor = (now, sim)
            return
        ahead = (sim - self._anchor[1]) / self._time_scale - (now - self._anchor[0])
        if ahead > 0:
            if self._wake.wait(ahead):
                self._wake.clear()
        elif ahead < -MAX_LAG_S:  # slower than real time: do not try to catch up in a burst
            self._anchor = (now, sim)

    # ------------------------------------------------------------------- helpers
    def _set_playing(self, playing: bool) -> None:
        self._playing = playing
        self._anchor = None
        self._rates.clear()

    def set_repeat(self, on: bool) -> None:
        """Start the scenario again ``REPEAT_HOLD_S`` after its end (a live demo keeps going)."""

        def set_it(loop):
            self.repeat = bool(on)

        self.submit("set repeat", set_it)

    def _repeat_when_over(self) -> None:
        duration = self.duration_s
        if self.repeat and self._playing and duration is not None:
            if float(self.published.snapshot.sim_time_s) >= float(duration) + REPEAT_HOLD_S:
                self._reset()
                self.published = self._publish(self._loop.snapshot)

    def _window_us(self) -> int:
        try:
            return int(self._settings.pipeline.feature.window_us)
        except AttributeError:
            return 50_000

    def _reset(self) -> None:
        self.resets += 1
        if self._rebuild_at_reset and self._parked is None:
            self._rebuild(None, None)
            self._last_error = None
            return
        self._window.clear()
        self._window_results = ()
        self._loop.reset()
        self._loop.apply(self._settings)
        self._anchor = None
        self._rates.clear()
        self._last_error = None

    def _rebuild(self, name: str | None, settings: LoopSettings | None) -> None:
        """A fresh loop for ``name`` (None: the scenario in use) with ``settings`` (None: those in force,
        or a new scenario's own)."""
        if name is None or name == self._scenario:
            self._load(self._scenario, self._settings if settings is None else settings)
        else:
            self._load(name, settings)

    def _load(self, name: str, settings: LoopSettings | None = None) -> None:
        """Replace the loop by one for scenario ``name``, with ``settings`` (None: that scenario's own)."""
        loop = self._make_loop(name)  # raises before anything changes when the name is bad
        if settings is not None:
            try:
                loop.apply(settings)
            except Exception:
                if hasattr(loop, "close"):
                    loop.close()
                raise
        self._end_replay()
        old = self._loop
        self._loop, self._scenario = loop, name
        self._settings = loop.settings if settings is None else settings
        self._rebuild_at_reset = False
        self._generation += 1
        with self._pending_lock:
            self._pending_settings = None  # meant for the old scenario
        if hasattr(old, "close"):
            old.close()
        self._window.clear()
        self._window_results = ()
        self._anchor = None
        self._rates.clear()

    def _report(self, title: str, exc: BaseException, client: Client | None) -> None:
        log.error("%s: %s", title, exc, exc_info=exc)
        self._last_error = f"{title}: {exc}"
        try:
            self._on_error(client, title, describe(exc))
        except Exception:  # a broken sink must not take the sim thread down
            log.exception("error sink failed")

    def _publish(self, snapshot: AnySnapshot) -> Published:
        self._seq += 1
        rtf, capacity, sps = self._rates.rates()
        pub = Published(
            seq=self._seq,
            snapshot=snapshot,
            settings=self._settings,
            scenario=self._scenario,
            playing=self._playing,
            rtf=rtf,
            capacity=capacity,
            steps_per_s=sps,
            error=self._last_error,
            window=self._window_results,
            scenario_obj=getattr(self._loop, "scenario", None),
            race=getattr(self._loop, "race", None),
            generation=self._generation,
            time_scale=self._time_scale,
            steps=self.steps_done,
        )
        for listener in self._listeners:
            try:
                listener(pub)
            except Exception:
                now = time.monotonic()
                if now - self._listener_failed_t > 60.0:
                    self._listener_failed_t = now
                    log.exception("a listener of the published snapshots failed (the simulation goes on)")
        return pub
