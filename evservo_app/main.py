"""The browser app: a viser server, the sim thread, and the GUI thread that pulls snapshots.

Start it with ``evservo app`` (or ``make demo``; :mod:`evservo_app.launch`), or from Python::

    from evservo_app.main import default_app
    app = default_app(host="127.0.0.1", port=8080).start()  # ... app.stop()

Three threads, one direction of data:

- the **sim thread** (:class:`evservo_app.logic.runner.SimRunner`) steps the closed loop at real time
  and publishes each snapshot;
- the **GUI thread** (:meth:`App.run_gui`) takes the latest snapshot ``gui_hz`` times a
  second and redraws the 3D scene, the images, the plots and the status line;
- viser's event loop runs the control callbacks, which only write settings and queue
  commands for the sim thread (:mod:`evservo_app.gui.controls`).

Every tab sees the same simulation (the GUI is server-wide); closing a tab changes
nothing. Errors anywhere become a notification and a log line, never a dead thread.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from typing import TYPE_CHECKING

import viser

from .gui import number_hint
from .gui.controls import Controls
from .gui.live_controls import LiveControls
from .gui.panels import Panels
from .gui.replay_controls import ReplayControls
from .gui.scene import Scene3D
from .gui.settings_file import SettingsFileControls
from .gui.steady_text import add_steady_markdown
from .gui.timeline_controls import TimelineControls
from .gui.upload_guard import UploadGuard
from .logic import plots
from .logic.data_folder import NO_DATA_FOLDER, DataFolder
from .logic.live_source import LiveSnapshot, live_status_markdown
from .logic.notify import Notifier
from .logic.replay_source import ReplaySnapshot, replay_status_markdown
from .logic.runner import Published, SimRunner
from .logic.settings_file import ScenarioBook
from .logic.status import behind, status_markdown
from .logic.timeline import Cursor, Timeline
from .logic.view import DVS, RGB, view_of
from .race.gui import RaceGUI
from .race.plan import LoopPlan, PlanHolder

if TYPE_CHECKING:
    from evservo.loop import LoopSettings

    from .logic.runner import LoopLike

log = logging.getLogger("evservo.app")

DEFAULT_GUI_HZ = 25.0
GUI_CPU_SHARE = 0.25
"""The most of the GUI thread's own CPU time per wall second while the simulation falls behind its chosen
time scale (:func:`~evservo_app.logic.status.behind`; an assumption, no source: a quarter, so that the
simulation keeps most of the interpreter they share). After an update that took ``c`` CPU seconds the next
waits at least ``c (1/share − 1)``; a loop that keeps its pace leaves the GUI at ``gui_hz``. An update
costs 12 ms of CPU alone (single loop, sudden start), about 20 ms beside the loop. The cap alone, measured
with a race and one tab (software WebGL), three alternating rounds: the app's RTF 0.24/0.33/0.33 uncapped,
0.35/0.37/0.40 capped, the page receiving 2.0–3.0 and 2.7–5.2 image updates a second (docs/results.md)."""


def page_url(host: str, port: int) -> str:
    """The address a browser opens for a server bound to ``host``: a wildcard becomes loopback
    (``0.0.0.0`` → 127.0.0.1, ``::`` → ::1) and an IPv6 address goes in brackets (RFC 3986 §3.2.2)."""
    host = {"0.0.0.0": "127.0.0.1", "": "127.0.0.1", "::": "::1"}.get(host, host)
    return f"http://[{host}]:{port}" if ":" in host else f"http://{host}:{port}"


def shown_view(pub: Published):
    """The view the main panels and the status line show of ``pub``: in a race, arm A's, under the settings
    arm A runs (its mode and source; :func:`evservo_app.race.loop.side_settings`)."""
    return view_of(pub.snapshot, pub.window, pub.race.a_settings if pub.race is not None else pub.settings)


class App:
    """The whole app. ``make_loop(name)`` builds a loop for scenario ``name``; ``settings``
    are the initial settings; nothing starts until :meth:`start`."""

    def __init__(
        self,
        make_loop: Callable[[str], LoopLike],
        settings: LoopSettings,
        scenarios: tuple[str, ...],
        scenario: str,
        *,
        host: str = "127.0.0.1",
        port: int = 8080,
        gui_hz: float = DEFAULT_GUI_HZ,
        realtime: bool = True,
        server: viser.ViserServer | None = None,
        repeat: bool = True,
        scene_every: int = 2,
        data: DataFolder = NO_DATA_FOLDER,
        plan: PlanHolder | None = None,
        book: ScenarioBook | None = None,
    ) -> None:
        if scenario not in scenarios:
            raise ValueError(f"scenario must be one of {scenarios}, got {scenario!r}")
        if not 1.0 <= gui_hz <= 60.0:
            raise ValueError(f"gui_hz must be in 1..60 Hz, got {gui_hz!r}")
        self.gui_hz = gui_hz
        self._plan = plan or PlanHolder()  # what make_loop builds beyond the scenario (race, latency budget)
        self.scene_every = max(1, int(scene_every))
        self.book = book or ScenarioBook()  # scenarios loaded from settings files (make_loop must read it too)
        self.ready = threading.Event()  # set once the page shows the simulation's first step (not "warming up")
        self.server = server or _quiet_server(host, port)
        self.notifier = Notifier(self.server)
        self.runner = SimRunner(make_loop, scenario, settings, realtime=realtime, on_error=self.notify)
        self.runner.repeat = repeat
        self.timeline = Timeline()  # every published step of the last 10 s (sim thread → GUI thread)
        self.cursor = Cursor(self.timeline)
        self.runner.add_listener(self.timeline.add)
        gui = self.server.gui
        gui.configure_theme(control_width="large", show_share_button=False, show_logo=False)
        gui.main_panel.dock_right()
        self.status = add_steady_markdown(gui, "starting …")
        self.timeline_controls = TimelineControls(gui, self.runner, self.timeline, self.cursor, self.notify)
        self.clip_hold = threading.Event()  # set while a clip moves the 3D view step by step: the GUI thread waits
        self.timeline_controls.clip.show_step, self.timeline_controls.clip.hold = self.show_step, self.clip_hold
        self.controls = Controls(
            gui,
            self.runner,
            settings,
            scenarios,
            scenario,
            self.notify,
            self._has_sd,
            defaults=self.book.settings,
            robot_top=lambda name: self.book.scenario(name).robot_top,
        )
        self.timeline_controls.follow(self.controls)
        self.replay = ReplayControls(gui, self.runner, self.notify, data=data)
        self.live = LiveControls(self.server, self.runner, self.notify)
        self.upload_guard = UploadGuard(self.server, self.replay.upload, self.replay.max_bytes, self.notify)
        self.settings_file = SettingsFileControls(
            self.server, self.runner, self.controls, self.book, self.notify, lambda: self.replay.data
        )
        number_hint.install(self.server)  # a word when text typed into a number box vanishes
        with gui.add_folder("View", expand_by_default=False):
            rates = {f"{gui_hz / k:g} Hz": k for k in (1, 2, 5, 25) if gui_hz / k >= 1}
            self.scene_rate = gui.add_dropdown(
                "3D view updates",
                tuple(rates),
                initial_value=next((r for r, k in rates.items() if k == self.scene_every), next(iter(rates))),
                hint="lower it when the page lags (software WebGL): the panels then stay live",
            )

        @self.scene_rate.on_update
        async def _(event: viser.GuiEvent) -> None:
            self.scene_every = rates.get(self.scene_rate.value, self.scene_every)

        frame_panel, event_panel = gui.add_panel(), gui.add_panel()
        self.panels = Panels(
            gui,
            event_panel.add_tab("Event camera", viser.Icon.EYE),
            frame_panel.add_tab("Frames · plots", viser.Icon.CHART_LINE),
        )
        for panel in (event_panel, frame_panel):  # two columns, the event camera at the left edge
            panel.dock_left()
            panel.set_width(330)
        main_panel = gui.main_panel
        main_panel.set_width(380)
        self.race = RaceGUI(
            self.server,
            plans=self._plan,
            runner=self.runner,
            settings=lambda: self.controls.settings,
            first=self.runner.published.scenario_obj,
            normal_panels=(event_panel, frame_panel),
            notify=self.notify,
        )
        self.server.initial_camera.position = (1.55, -1.35, 1.05)
        self.server.initial_camera.look_at = (0.45, 0.0, 0.15)
        first = view_of(self.runner.published.snapshot, (), settings)
        self.scene = Scene3D(self.server, n_robots=max(1, len(first.robot_poses)))
        self._stop = threading.Event()
        self._gui_thread: threading.Thread | None = None
        self._gui_times: list[float] = []
        self.gui_rate_hz: float | None = None
        self.updates = 0
        self._generation_shown = 0
        self._shown_live = True  # the last update drew the newest record (not the timeline's at a cursor)
        self._status_t = 0.0

    # --------------------------------------------------------------------- life
    @property
    def url(self) -> str:
        return page_url(self.server.get_host(), self.server.get_port())

    def start(self) -> App:
        self.runner.start()
        self._gui_thread = threading.Thread(target=self.run_gui, name="evservo-gui", daemon=True)
        self._gui_thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._gui_thread is not None:
            self._gui_thread.join(5.0)
        self.runner.stop()
        self.server.stop()
        self.replay.close()
        self.live.close()

    # --------------------------------------------------------------- GUI thread
    def run_gui(self) -> None:
        """Pull the latest snapshot ``gui_hz`` times a second until :meth:`stop`. With no tab open only the
        status line is kept (at 2 Hz): drawing the panels for nobody cost the race in the app half its
        speed (``python -m evservo_app.measure --race ... --tabs 0``: docs/results.md). While the simulation falls
        behind its pace, an update's CPU time holds the next one back to keep the GUI within
        :data:`GUI_CPU_SHARE`."""
        period = 1.0 / self.gui_hz
        next_t = time.perf_counter()
        last_seq = -1
        while not self._stop.is_set():
            if self.clip_hold.is_set():  # a clip renders the 3D view at its own steps; redraw all after it
                last_seq, self._shown_live = -1, False
                self._stop.wait(period)
                continue
            latest = self.runner.published
            pub = self.cursor.shown(latest)  # the newest record, or the timeline's at the cursor
            watched = bool(self.server.get_clients())
            if not watched:  # no tab: panels drawn for nobody would only slow the loops
                last_seq, self._shown_live = -1, False  # the first tab to connect gets everything redrawn
                self._gui_times.clear()  # the GUI rate counts from then, not across the time without a tab
                if time.perf_counter() - self._status_t > 0.5:
                    self._refresh_status(pub)  # the status (and `ready`) stays current at 2 Hz
            elif pub.seq != last_seq:
                last_seq = pub.seq
                cpu0 = time.thread_time()
                self.update_once(pub, live=pub is latest)
                if behind(pub):  # the simulation cannot keep its pace: the GUI yields it the interpreter
                    spent = time.thread_time() - cpu0
                    next_t = max(next_t, time.perf_counter() + spent * (1.0 / GUI_CPU_SHARE - 1.0) - period)
            elif time.perf_counter() - self._status_t > 0.5:
                self._refresh_status(pub)  # paused (or a cursor held): keep the status line current at 2 Hz
            if watched:
                self._update_timeline(latest)
            next_t += period
            delay = next_t - time.perf_counter()
            if delay < -period:  # fell behind (a slow update): do not burst to catch up
                next_t = time.perf_counter()
            self._stop.wait(max(0.0, delay))

    def update_once(self, pub: Published | None = None, live: bool = True) -> None:
        """One GUI refresh from ``pub`` (default: the latest); ``live=False``: ``pub`` is the timeline's record
        at the cursor (the controls keep the settings in force; the error plot shows the timeline's steps up to
        the cursor). Errors become a notification."""
        pub = pub or self.runner.published
        try:
            if pub.generation != self._generation_shown:
                self._generation_shown = pub.generation
                self.controls.adopt(pub.settings, pub.scenario)  # a new loop brings its settings
            if live:
                self.controls.band.show_in_use(getattr(pub.snapshot, "band_us", None))  # while it follows τ_b
            self.controls.flush_writes()
            view = shown_view(pub)
            # a scrubbed step, and the first update back at live, always move the 3D view
            move = not (live and self._shown_live) or self.updates % self.scene_every == 0
            self._shown_live = live
            if move:
                with self.server.atomic():  # arm, robots and cameras move together
                    self.scene.update(view, pub.scenario_obj)
            if pub.race is None:
                errors = None if live else self._errors_at(view.sim_time_s)
                self.panels.update(view, errors)
            self.race.update(pub, view, move, plot_now=not live)
            self._tick()
            self._refresh_status(pub, view)
            self.updates += 1
        except Exception as exc:
            log.exception("GUI update failed")
            self.notify(None, "Display update failed", str(exc), throttle_s=10.0)

    def show_step(self, pub: Published) -> None:
        """Move the 3D view (both arms in a race) to ``pub``'s step: a clip's render of it (:attr:`clip_hold`)."""
        view = shown_view(pub)
        with self.server.atomic():
            self.scene.update(view, pub.scenario_obj)
            if pub.race is not None:
                self.race.update(pub, view, True)

    def _errors_at(self, t_s: float):
        """The error chart's data from the timeline's steps up to ``t_s`` (sim s): what a scrubbed plot shows."""
        return plots.error_data(*self.timeline.error_rows(t_s))

    def _update_timeline(self, latest: Published) -> None:
        try:
            self.timeline_controls.update(latest)
        except Exception as exc:
            log.exception("timeline update failed")
            self.notify(None, "Timeline update failed", str(exc), throttle_s=10.0)

    def _refresh_status(self, pub: Published, view=None) -> None:
        self._status_t = time.perf_counter()
        try:
            view = view or shown_view(pub)
            self.controls.sync(pub.playing)
            self.controls.flush_writes()
            self.replay.sync(self.runner.replaying)
            self.live.sync(pub.snapshot)
            if isinstance(pub.snapshot, LiveSnapshot):
                self.status.content = live_status_markdown(pub.snapshot, pub.playing)
            elif isinstance(pub.snapshot, ReplaySnapshot):
                self.status.content = replay_status_markdown(pub.snapshot, pub.playing)
            else:
                self.status.content = status_markdown(view, pub, self.gui_rate_hz)
            if not self.ready.is_set() and (pub.steps > 0 or pub.error is not None or not pub.playing):
                self.ready.set()  # the page shows the running (or paused, or failed) simulation now
        except Exception as exc:
            log.exception("status update failed")
            self.notify(None, "Status update failed", str(exc), throttle_s=10.0)

    def _tick(self) -> None:
        now = time.perf_counter()
        self._gui_times.append(now)
        while len(self._gui_times) > 2 and now - self._gui_times[0] > 2.0:
            self._gui_times.pop(0)
        if len(self._gui_times) >= 2:
            self.gui_rate_hz = (len(self._gui_times) - 1) / (self._gui_times[-1] - self._gui_times[0])

    def wait_ready(self, timeout_s: float | None = None) -> bool:
        """Block until the page shows the simulation's first step (or its pause, or its error): what
        ``evservo app`` waits for before it prints the URL. False when ``timeout_s`` passed first."""
        return self.ready.wait(timeout_s)

    # ------------------------------------------------------------------ helpers
    @property
    def plan(self) -> LoopPlan:
        """What the next loop is built with beyond its scenario (race pair, latency budget)."""
        return self._plan.plan

    @plan.setter
    def plan(self, plan: LoopPlan) -> None:
        self._plan.plan = plan

    def _has_sd(self, stage: int) -> bool:
        """Whether the camera stage ``stage`` servoes with (2: DVS, 3: conventional) has an s_d."""
        sd = getattr(self.runner.published.snapshot, "s_d_px_by_source", None) or {}
        return (DVS if stage == 2 else RGB) in sd

    def notify(self, client: viser.ClientHandle | None, title: str, body: str, *, throttle_s: float = 0.0) -> None:
        """A notification in ``client``'s tab (``None``: every tab) and a log line (:class:`Notifier`)."""
        self.notifier(client, title, body, throttle_s=throttle_s)


def _quiet_server(host: str, port: int) -> viser.ViserServer:
    """A viser server without viser's own banner: it prints its URL as it is built, before the app is set up;
    ``evservo app`` prints the one that counts once the page shows the simulation (:meth:`App.wait_ready`)."""
    import rich

    console = rich.get_console()
    quiet, console.quiet = console.quiet, True
    try:
        return viser.ViserServer(host=host, port=port, label="evservo", verbose=False)
    finally:
        console.quiet = quiet


def default_app(
    host: str = "127.0.0.1", port: int = 8080, scenario: str | None = None, data: DataFolder | None = None, **kwargs
) -> App:
    """The app over the real closed loop (:mod:`evservo.loop`) and the built-in scenarios. ``data``: the
    :class:`~evservo_app.logic.data_folder.DataFolder` server-path replay reads (None: as ``evservo app``
    does, the project's shared recordings when present); ``kwargs`` go to :class:`App`."""
    from .logic.data_folder import default_data_dir
    from .logic.scenarios import default_settings, scenario_names
    from .race.plan import make_loop_factory

    data = DataFolder.at(default_data_dir()) if data is None else data

    names = scenario_names()
    chosen = scenario or names[0]
    if chosen not in names:
        if not str(chosen).endswith(".toml"):
            raise ValueError(f"--scenario must be one of {', '.join(names)} or a .toml file; got {chosen!r}")
        names = (chosen,) + names  # a TOML scenario file joins the dropdown
    plan = PlanHolder()
    book = kwargs.pop("book", None) or ScenarioBook()
    return App(
        make_loop_factory(lambda: plan.plan, book.scenario),
        default_settings(chosen),
        names,
        chosen,
        host=host,
        port=port,
        data=data,
        plan=plan,
        book=book,
        **kwargs,
    )
