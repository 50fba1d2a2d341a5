"""The "Replay a recording" folder: upload a file or give a path on the server, replay it, go back.

Loading (size and sensor checks, reading; AEDAT4 in a child process with a timeout) runs in
a worker thread, off viser's event loop. A file that cannot be replayed gives a notification
in the tab that asked, naming the file and the problem, and changes nothing else. A good
one replaces the simulation in the sim thread (:meth:`app.runner.SimRunner.start_replay`):
the arm idles, the event, cluster and AVF panels and the Δt histogram show the recording,
and the pipeline sliders apply to it at the next packet.
"""

from __future__ import annotations

import asyncio
import logging
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import viser

from .replay_source import UPLOAD_LIMIT_BYTES, Recording, ReplayLoop, load_recording, save_upload
from .runner import SimRunner

log = logging.getLogger("evservo.app")

TITLE_BAD = "Cannot replay the recording"
EXAMPLE_PATH = "../shared/data/dvs128/DVS128-2017-03-21-short.aedat"

Notify = Callable[[Any, str, str], None]


class ReplayControls:
    """Builds the folder in the current GUI container and wires it to ``runner``."""

    def __init__(
        self, gui: viser.GuiApi, runner: SimRunner, notify: Notify, max_bytes: int = UPLOAD_LIMIT_BYTES
    ) -> None:
        self._runner = runner
        self._notify = notify
        self.max_bytes = max_bytes
        self._tmp = tempfile.TemporaryDirectory(prefix="evservo-upload-")
        with gui.add_folder("Replay a recording", expand_by_default=False):
            self.upload = gui.add_upload_button(
                "Upload a recording",
                icon=viser.Icon.UPLOAD,
                hint=f"AEDAT 2.0 (jAER DVS128), AEDAT4 or evservo .npz, up to {max_bytes / 2**20:g} MiB",
            )
            self.path = gui.add_text(
                "File on the server",
                EXAMPLE_PATH,
                hint="a path on the machine that runs the app (relative to its working directory)",
            )
            self.replay_file = gui.add_button("Replay file", icon=viser.Icon.PLAYER_PLAY)
            self.back = gui.add_button("Back to simulation", icon=viser.Icon.ARROW_BACK_UP, disabled=True)
        self.upload.on_upload(self._on_upload)
        self.replay_file.on_click(self._on_path)
        self.back.on_click(self._on_back)

    def close(self) -> None:
        self._tmp.cleanup()

    # ---------------------------------------------------------------- callbacks
    def _expected_sensor(self):
        return self._runner.published.settings.pipeline.sensor_size

    async def _on_upload(self, event: viser.GuiEvent) -> None:
        file = self.upload.value
        name = Path(file.name or "upload").name
        await self._load_and_start(event.client, name, lambda: self._from_upload(name, file.content))

    def _from_upload(self, name: str, content: bytes) -> Recording:
        path = save_upload(name, content, self._tmp.name, self.max_bytes)
        try:
            return load_recording(path, self._expected_sensor(), name=name, max_bytes=self.max_bytes)
        finally:
            path.unlink(missing_ok=True)  # the events are in memory now

    async def _on_path(self, event: viser.GuiEvent) -> None:
        text = str(self.path.value).strip()
        if not text:
            self._notify(event.client, TITLE_BAD, "give the path of a recording on the server first")
            return
        await self._load_and_start(
            event.client,
            text,
            lambda: load_recording(
                Path(text).expanduser(), self._expected_sensor(), name=text, max_bytes=self.max_bytes
            ),
        )

    async def _load_and_start(self, client: Any, name: str, load: Callable[[], Recording]) -> None:
        try:
            recording = await asyncio.to_thread(load)
        except ValueError as exc:
            self._notify(client, TITLE_BAD, str(exc))
            return
        except Exception as exc:  # never into viser
            log.exception("loading %s failed", name)
            self._notify(client, TITLE_BAD, f"{name}: {exc}")
            return
        self._runner.start_replay(lambda idle, settings: ReplayLoop(recording, settings, idle), client)

    async def _on_back(self, event: viser.GuiEvent) -> None:
        self._runner.stop_replay(event.client)

    def sync(self, replaying: bool) -> None:
        """Enable 'Back to simulation' only while replaying (called by the GUI thread)."""
        if self.back.disabled == replaying:
            self.back.disabled = not replaying
