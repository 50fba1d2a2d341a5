"""The "Replay a recording" folder: upload a file or name one in the app's data folder, replay it, go back.

Loading (size and sensor checks, reading; AEDAT4 in a child process with a timeout) runs in
a worker thread, off viser's event loop. A file that cannot be replayed gives a notification
in the tab that asked, naming the file and the problem — never a server path, file content or
a size (:mod:`evservo_app.logic.data_folder`) — and changes nothing else; the full message goes to the
server log. Server files come only from the data folder: any other name gets one and the same
refusal. Uploads are refused as soon as their declared or received size passes the limit
(:mod:`evservo_app.gui.upload_guard`). A good recording replaces the simulation in the sim thread
(:meth:`evservo_app.logic.runner.SimRunner.start_replay`): the arm idles, the event, cluster and AVF panels and
the Δt histogram show the recording, and the pipeline sliders apply to it at the next packet.
"""

from __future__ import annotations

import asyncio
import logging
import tempfile
from collections.abc import Callable
from pathlib import Path

import viser

from ..logic.data_folder import NO_DATA_FOLDER, DataFolder, scrub
from ..logic.notify import Notify, describe, guarded
from ..logic.replay_source import UPLOAD_LIMIT_BYTES, Recording, ReplayLoop, load_recording, save_upload
from ..logic.runner import SimRunner

log = logging.getLogger("evservo.app")

TITLE_BAD = "Cannot replay the recording"


class ReplayControls:
    """Builds the folder in the current GUI container and wires it to ``runner``; server files come
    from ``data`` only."""

    def __init__(
        self,
        gui: viser.GuiApi,
        runner: SimRunner,
        notify: Notify,
        max_bytes: int = UPLOAD_LIMIT_BYTES,
        data: DataFolder = NO_DATA_FOLDER,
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
            self.path = gui.add_text("File on the server", "")
            self.replay_file = gui.add_button("Replay file", icon=viser.Icon.PLAYER_PLAY)
            self.back = gui.add_button("Back to simulation", icon=viser.Icon.ARROW_BACK_UP, disabled=True)
        self.set_data_folder(data)
        self.upload.on_upload(guarded(notify, "upload the recording", self._on_upload))
        self.replay_file.on_click(guarded(notify, "replay the file", self._on_path))
        self.back.on_click(guarded(notify, "return to the simulation", self._runner.stop_replay))

    def set_data_folder(self, data: DataFolder) -> None:
        """Replay server files from ``data`` (``DataFolder()``: not at all); shows it in the controls."""
        self.data = data
        names = data.names()
        if data.enabled:
            self.path.hint = f"a recording in the app's data folder ({data.describe()})"
            if not self.path.value and names:
                self.path.value = names[0]
        else:
            self.path.hint = "off: the app was started without --data-dir; upload the recording instead"
        self.path.disabled = self.replay_file.disabled = not data.enabled

    def close(self) -> None:
        self._tmp.cleanup()

    # ---------------------------------------------------------------- callbacks
    async def _on_upload(self, client: viser.ClientHandle | None) -> None:
        file = self.upload.value
        self.upload._impl.value = viser.UploadedFile("", b"")  # do not keep up to max_bytes alive in the handle
        name = Path(file.name or "upload").name or "upload"
        await self._load_and_start(client, name, lambda: self._from_upload(name, file.content))

    def _from_upload(self, name: str, content: bytes) -> tuple[Recording, dict[str, str]]:
        where = {self._tmp.name: "(upload)", str(Path(self._tmp.name) / name): name}
        try:
            path = save_upload(name, content, self._tmp.name, self.max_bytes)
        except OSError as exc:  # the server's fault, not the file's: say so, without the server's paths
            why = exc.strerror or type(exc).__name__
            raise ValueError(
                f"{name} could not be stored on the server to be read ({why}); try again once the server "
                "has room, or replay it as a file on the server"
            ) from exc
        except ValueError as exc:
            raise ValueError(scrub(describe(exc), where)) from exc
        where = {str(path): name, **where}  # a long name is stored shorter: messages still say the given one
        try:
            # any sensor: the replay runs the pipeline at the recording's own size (issue 20)
            return load_recording(path, None, name=name, max_bytes=self.max_bytes), where
        except (ValueError, OSError) as exc:
            raise ValueError(scrub(describe(exc), where)) from exc
        finally:
            path.unlink(missing_ok=True)  # the events are in memory now

    async def _on_path(self, client: viser.ClientHandle | None) -> None:
        text = str(self.path.value).strip()
        await self._load_and_start(client, text, lambda: self._from_data_folder(text))

    def _from_data_folder(self, text: str) -> tuple[Recording, dict[str, str]]:
        real = self.data.resolve(text)  # the one refusal for any name outside, missing or odd
        shown = self.data.shown_name(real)
        where = {str(real): shown, str(self.data.root): "(the data folder)"}
        try:
            return load_recording(real, None, name=text, max_bytes=self.max_bytes), where
        except (ValueError, OSError) as exc:
            raise ValueError(scrub(describe(exc), where)) from exc

    async def _load_and_start(
        self, client: viser.ClientHandle | None, name: str, load: Callable[[], tuple[Recording, dict]]
    ) -> None:
        try:
            recording, _ = await asyncio.to_thread(load)
        except ValueError as exc:
            log.warning("%s %r: %s", TITLE_BAD, name, exc.__cause__ or exc)  # the log keeps the full message
            self._notify(client, TITLE_BAD, str(exc))
            return
        except Exception as exc:  # never into viser, never a server path into the page
            log.exception("loading %r failed", name)
            self._notify(client, TITLE_BAD, f"{name}: {type(exc).__name__} while reading it; see the server log")
            return
        self._runner.start_replay(lambda idle, settings: ReplayLoop(recording, settings, idle), client)

    def sync(self, replaying: bool) -> None:
        """Enable 'Back to simulation' only while replaying (called by the GUI thread)."""
        if self.back.disabled == replaying:
            self.back.disabled = not replaying
