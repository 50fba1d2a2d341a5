"""The "Settings file" folder: export the settings as a scenario TOML (a download), load one (upload or a
file in the app's data folder).

The file is the core's scenario format (:mod:`evservo_app.logic.settings_file`): ``evservo run FILE.toml``
runs the same run headless, ``evservo replay|live --config FILE.toml`` take its pipeline and tracker.
A file that cannot be loaded — not TOML, a wrong key, an impossible value, too big — is one notification
in the tab that sent it, naming the line or key and the fix; nothing changes. A good one whose world is the
running scenario's gives its settings to the controls and the loop (the run goes on, as Defaults does);
any other joins the scenario dropdown and starts from t = 0. Uploads are refused while they arrive past the
size of a scenario file (:class:`~evservo_app.gui.upload_guard.UploadGuard`).
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from typing import TYPE_CHECKING

import viser

from evservo.loop.scenario_toml import MAX_TOML_BYTES

from ..logic import settings_file as sf
from ..logic.data_folder import DataFolder
from ..logic.notify import Notify, guarded
from ..logic.runner import SimRunner
from .upload_guard import UploadGuard

if TYPE_CHECKING:
    from evservo.loop import Scenario

    from .controls import Controls

log = logging.getLogger("evservo.app")

TITLE_BAD = "Settings file not loaded"
NOTE_SECONDS = 6.0
"""How long the confirmation of an export or a load stays open (s)."""


class SettingsFileControls:
    """Builds the folder in the current GUI container; ``data_of()`` is the data folder server files come from."""

    def __init__(
        self,
        server: viser.ViserServer,
        runner: SimRunner,
        controls: Controls,
        book: sf.ScenarioBook,
        notify: Notify,
        data_of: Callable[[], DataFolder],
    ) -> None:
        self._runner, self._controls, self._book = runner, controls, book
        self._notify, self._data_of = notify, data_of
        gui = server.gui
        with gui.add_folder("Settings file", expand_by_default=False):
            self.export = gui.add_button(
                "Export settings (TOML)",
                icon=viser.Icon.DOWNLOAD,
                hint="the scenario with every setting in force, as a TOML file (units of the command line: τ, ε in "
                "µs); `evservo run FILE.toml` runs the same run headless",
            )
            self.upload = gui.add_upload_button(
                "Load settings (TOML)",
                icon=viser.Icon.UPLOAD,
                mime_type=".toml",
                hint="a scenario TOML file (an exported one, or docs/scenarios.md); same scenario: its settings "
                "take effect now; another: it starts from t = 0",
            )
            self.path = gui.add_text("Settings file on the server", "", hint="a .toml file in the app's data folder")
            self.load_file = gui.add_button("Load settings file", icon=viser.Icon.FILE_IMPORT)
        self.guard = UploadGuard(server, self.upload, MAX_TOML_BYTES, notify)
        self.export.on_click(guarded(notify, "export the settings", self._export))
        self.upload.on_upload(guarded(notify, "load the settings file", self._on_upload))
        self.load_file.on_click(guarded(notify, "load the settings file", self._on_path))

    # ------------------------------------------------------------------ export
    def current_scenario(self) -> Scenario:
        """The scenario the loop runs (with its latency budget), or, while a recording replays, the one named."""
        pub = self._runner.published
        return pub.scenario_obj if pub.scenario_obj is not None else self._book.scenario(pub.scenario)

    def export_text(self) -> tuple[str, str]:
        """(file name, TOML text) of the running scenario with the settings the controls hold."""
        with self._controls.lock:
            settings = self._controls.settings
        return sf.export_text(self.current_scenario(), settings)

    def _export(self, client: viser.ClientHandle | None) -> None:
        if client is None:
            raise ValueError("no tab asked for the file; press 'Export settings' in the page")
        name, text = self.export_text()
        client.send_file_download(name, text.encode("utf-8"), save_immediately=True)
        _confirm(client, "Settings exported", f"{name}: run it headless with `evservo run {name}`")

    # -------------------------------------------------------------------- load
    def _on_upload(self, client: viser.ClientHandle | None) -> None:
        file = self.upload.value
        self.upload._impl.value = viser.UploadedFile("", b"")  # do not keep the content in the handle
        self.load(client, file.name or "upload.toml", file.content)

    def _on_path(self, client: viser.ClientHandle | None) -> None:
        text = str(self.path.value).strip()
        data = self._data_of()
        real = data.resolve(text)  # the one refusal for any name outside the folder, missing or odd
        with open(real, "rb") as f:
            content = f.read(MAX_TOML_BYTES + 1)
        self.load(client, data.shown_name(real), content)

    def load(self, client: viser.ClientHandle | None, name: str, content: bytes) -> None:
        """Check the file, then apply it (module docstring); a bad one is a notification, nothing changed."""
        try:
            scenario = sf.read_settings_file(name, content)
        except ValueError as exc:
            log.warning("%s: %s", TITLE_BAD, exc)
            self._notify(client, TITLE_BAD, str(exc))
            return
        if sf.same_world(scenario, self.current_scenario()) and not self._runner.replaying:
            self._controls.adopt(scenario.settings)
            self._controls.request(scenario.settings, client)
            _confirm(client, "Settings loaded", f"{name}: the run goes on with its settings")
            return
        dropdown = self._controls.scenario
        label = self._entry_of(scenario, tuple(dropdown.options))
        if label is None:
            label = self._book.add(scenario, tuple(dropdown.options))
            dropdown.options = (*dropdown.options, label)
        self._runner.rebuild(scenario.settings, client, name=label)
        _confirm(client, "Scenario loaded", f"{name}: scenario {label!r} starts from t = 0")

    def _entry_of(self, scenario: Scenario, entries: tuple[str, ...]) -> str | None:
        """The dropdown's entry whose world ``scenario`` is (a built-in's exported file is that built-in), or None."""
        for name in entries:
            try:
                if sf.same_world(scenario, self._book.scenario(name)):
                    return name
            except ValueError:  # a TOML entry whose file changed or went since the app started
                continue
        return None


def _confirm(client: viser.ClientHandle | None, title: str, body: str) -> None:
    log.info("%s: %s", title, body)
    if client is None:
        return
    try:
        client.add_notification(title, body, color="green", auto_close_seconds=NOTE_SECONDS)
    except Exception:  # a tab that closed meanwhile
        log.exception("could not confirm to a client")
