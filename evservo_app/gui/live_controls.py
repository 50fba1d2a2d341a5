"""The "Live camera" folder: connect to a DV network stream or a USB event camera, record a clip, disconnect.

Connecting (:meth:`evservo_app.logic.live_source.LiveFeed.open`: the reader child starts, then reports the
sensor's resolution) runs in a worker thread, off viser's event loop. A source that cannot be opened —
connection refused, no camera found, a stream of frames only, no answer — gives a notification in the tab
that asked, naming the source, what is wrong and how to fix it, and changes nothing else. A connected source
replaces the simulation in the sim thread (:meth:`evservo_app.logic.runner.SimRunner.start_replay`, as a
replay does): the arm is not driven, the event, transition, cluster and AVF panels, the tracker's clusters
and the Δt histogram show the live events at the sensor's own size, and the pipeline sliders apply at the
next packet. A stream that stops is waited for and reconnected by the source itself; the status line says so.

"Start recording" keeps the events received; "Stop and download" writes them to an AEDAT4 file atomically
(:func:`evservo.io.write_events`, in a temporary folder of the server that is emptied right after) and sends
it to the tab that asked as a download (``live-YYYYMMDD-HHMMSS.aedat4``). Nothing is kept on the server.
"""

from __future__ import annotations

import asyncio
import logging
import tempfile
import time
from pathlib import Path

import viser

from evservo.io import write_events

from ..logic.live_source import KINDS, LiveFeed, LiveLoop, LiveSnapshot, live_config
from ..logic.notify import Notify, guarded
from ..logic.runner import SimRunner

log = logging.getLogger("evservo.app")

TITLE_BAD = "Cannot connect to the live source"
TITLE_RECORD = "Cannot save the clip"
DEFAULT_ADDRESS = "127.0.0.1:7777"


def clip_name(now: float | None = None) -> str:
    """``live-YYYYMMDD-HHMMSS.aedat4`` (local time), the name a clip downloads under."""
    return time.strftime("live-%Y%m%d-%H%M%S.aedat4", time.localtime(now))


class LiveControls:
    """Builds the folder in the current GUI container and wires it to ``runner``."""

    def __init__(self, server: viser.ViserServer, runner: SimRunner, notify: Notify) -> None:
        gui = server.gui
        self._server = server
        self._runner = runner
        self._notify = notify
        self._feed: LiveFeed | None = None  # the one most recently connected (closed by the runner when replaced)
        self._connecting = False
        with gui.add_folder("Live camera", expand_by_default=False):
            self.kind = gui.add_dropdown("Live source", KINDS, initial_value=KINDS[0])
            self.address = gui.add_text(
                "Stream (HOST:PORT)", DEFAULT_ADDRESS, hint="DV's 'Network TCP server' output or `evservo stream`"
            )
            self.serial = gui.add_text("Camera serial", "", hint="blank: the first camera found", disabled=True)
            self.connect = gui.add_button("Connect", icon=viser.Icon.PLUG_CONNECTED)
            self.info = gui.add_markdown("Not connected: the arm follows the simulation.")
            self.start_rec = gui.add_button("Start recording", icon=viser.Icon.PLAYER_RECORD, disabled=True)
            self.stop_rec = gui.add_button("Stop and download", icon=viser.Icon.DOWNLOAD, disabled=True)
            self.disconnect = gui.add_button("Disconnect", icon=viser.Icon.PLUG_CONNECTED_X, disabled=True)
        self.kind.on_update(guarded(notify, "choose the live source", self._on_kind))
        self.connect.on_click(guarded(notify, "connect to the live source", self._on_connect))
        self.start_rec.on_click(guarded(notify, "start recording", self._on_start_recording))
        self.stop_rec.on_click(guarded(notify, "save the clip", self._on_stop_recording))
        self.disconnect.on_click(guarded(notify, "disconnect the live source", self._on_disconnect))

    # ---------------------------------------------------------------- callbacks
    async def _on_kind(self, client: viser.ClientHandle | None) -> None:
        camera = self.kind.value == KINDS[1]
        self.address.disabled, self.serial.disabled = camera, not camera

    async def _on_connect(self, client: viser.ClientHandle | None) -> None:
        if self._connecting:
            return
        try:
            config = live_config(self.kind.value, self.address.value, self.serial.value)
        except ValueError as exc:
            self._notify(client, TITLE_BAD, str(exc))
            return
        self._connecting = True
        self.connect.disabled = True
        self.info.content = f"Connecting to {config.name} … (up to {config.connect_timeout_s:g} s)"
        try:
            feed = await asyncio.to_thread(LiveFeed.open, config)
        except ValueError as exc:
            log.warning("%s %s: %s", TITLE_BAD, config.name, exc)
            self.info.content = f"Not connected: {exc}"
            self._notify(client, TITLE_BAD, str(exc))
            return
        except Exception as exc:  # never into viser
            log.exception("connecting to %s failed", config.name)
            self.info.content = f"Not connected: {type(exc).__name__}; see the server log"
            self._notify(client, TITLE_BAD, f"{config.name}: {type(exc).__name__} while connecting; see the server log")
            return
        finally:
            self._connecting = False
            self.connect.disabled = False
        self._feed = feed

        def make(idle, settings):
            try:
                return LiveLoop(feed, settings, idle)
            except BaseException:
                feed.close()
                raise

        self._runner.start_replay(make, client)

    async def _on_start_recording(self, client: viser.ClientHandle | None) -> None:
        feed = self._live_feed()
        feed.start_recording()

    async def _on_stop_recording(self, client: viser.ClientHandle | None) -> None:
        feed = self._live_feed()
        events = feed.stop_recording()
        if events.size == 0:
            self._notify(client, TITLE_RECORD, "the clip holds no events (none arrived meanwhile); nothing saved")
            return
        name = clip_name()
        size = feed.sensor_size
        try:
            content = await asyncio.to_thread(self._write_clip, events, size, name)
        except (ValueError, OSError) as exc:
            log.warning("%s %s: %s", TITLE_RECORD, name, exc)
            why = getattr(exc, "strerror", None) or str(exc)
            self._notify(client, TITLE_RECORD, f"{name} could not be written on the server ({why})")
            return
        target = self._server if client is None else client  # no tab asked (a test): every tab gets it
        target.send_file_download(name, content, save_immediately=True)
        log.info("clip %s: %d events, %d bytes sent as a download", name, events.size, len(content))

    @staticmethod
    def _write_clip(events, size, name: str) -> bytes:
        """The clip as AEDAT4 bytes, written atomically in a temporary folder that is removed after."""
        with tempfile.TemporaryDirectory(prefix="evservo-clip-") as tmp:
            path = write_events(Path(tmp) / name, events, size)
            return path.read_bytes()

    async def _on_disconnect(self, client: viser.ClientHandle | None) -> None:
        self._runner.stop_replay(client)

    # ---------------------------------------------------------------- helpers
    def _live_feed(self) -> LiveFeed:
        snap = self._runner.published.snapshot
        feed = self._feed
        if not isinstance(snap, LiveSnapshot) or feed is None or feed.name != snap.live_name:
            raise ValueError("no live source is connected; press 'Connect' first")
        return feed

    def sync(self, snapshot) -> None:
        """Buttons and the folder's line as the published ``snapshot`` says (called by the GUI thread)."""
        live = isinstance(snapshot, LiveSnapshot)
        recording = live and snapshot.recording
        for handle, disabled in (
            (self.disconnect, not live),
            (self.start_rec, not live or recording),
            (self.stop_rec, not recording),
        ):
            if handle.disabled != disabled:
                handle.disabled = disabled
        if live:
            text = f"Connected to {snapshot.live_name}: {snapshot.live_status}."
        elif not self._connecting and self.info.content.startswith("Connected"):
            text = "Not connected: the arm follows the simulation."
        else:
            return
        if self.info.content != text:
            self.info.content = text

    def close(self) -> None:
        """Stop the feed most recently connected (the app is stopping)."""
        if self._feed is not None:
            self._feed.close()
