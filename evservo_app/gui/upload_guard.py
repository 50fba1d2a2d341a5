"""Uploads refused while they arrive, not after viser has buffered all of them.

viser (1.1) gathers an upload's parts in memory and calls ``on_upload`` only when the whole file
is there: a 200 MB upload took the server from 515 to 783 MB before the app's 64 MiB check, 85 s
later. The browser announces each upload with a ``FileTransferStartUpload`` message (its name,
``size_bytes`` and ``part_count``; 512 KiB parts, viser's ``UploadButton.tsx``), then sends the
parts without waiting. :class:`UploadGuard` handles the same messages right after viser does and
drops a transfer — viser then ignores its later parts — as soon as:

- the declared size passes the limit, or the declared parts could not fit in it;
- the bytes received pass the limit or the declared size (a client that lies about its size);
- another upload to the app is still arriving (so memory is bounded by one limit, not by tabs).

The tab that sent it gets a notification that names the file and the limit; its upload
progress is ended (a final acknowledgement, so the button works again, and its progress
notification removed). This reaches into viser's upload bookkeeping (``GuiApi`` internals, checked
by tests/app/test_upload_guard.py against the installed viser).
"""

from __future__ import annotations

import logging

import viser
from viser import _messages

from ..logic.notify import Notify

log = logging.getLogger("evservo.app")

TITLE = "Upload refused"
MIN_PART_BYTES = 1024
"""Smallest part a client may announce on average (bytes; viser's own client sends 512 KiB parts).
Bounds the bookkeeping of a client that splits a small file into millions of parts."""


class UploadGuard:
    """Watches uploads to the upload button ``button`` of ``server`` and refuses them early."""

    def __init__(
        self, server: viser.ViserServer, button: viser.GuiUploadButtonHandle, max_bytes: int, notify: Notify
    ) -> None:
        self._server = server
        self._uuid = button._impl.uuid
        self.max_bytes = int(max_bytes)
        self._notify = notify
        gui = server.gui
        self._states: dict[str, dict] = gui._current_file_upload_states  # viser's in-flight uploads, by transfer id
        gui._websock_interface.register_handler(_messages.FileTransferStartUpload, self._on_start)
        gui._websock_interface.register_handler(_messages.FileTransferPart, self._on_part)
        self.refused: list[str] = []  # transfer ids refused (for tests)

    def _mine(self, transfer_uuid: str) -> bool:
        state = self._states.get(transfer_uuid)
        return state is not None and state.get("_evservo_button") == self._uuid

    def _on_start(self, client_id: int, message: _messages.FileTransferStartUpload) -> None:
        """Runs after viser's own handler has registered the transfer."""
        if message.source_component_uuid != self._uuid or message.transfer_uuid not in self._states:
            return
        self._states[message.transfer_uuid]["_evservo_button"] = self._uuid
        name, size, parts = message.filename, message.size_bytes, message.part_count
        busy = [t for t in self._states if t != message.transfer_uuid and self._mine(t)]
        limit = f"{self.max_bytes / 2**20:g} MiB"
        if not isinstance(size, int) or size > self.max_bytes:
            mib = f"{size / 2**20:.1f} MiB" if isinstance(size, int) else "of unknown size"
            self._refuse(client_id, message.transfer_uuid, name, f"{name} is {mib}, more than the upload limit of "
                         f"{limit}; cut the recording shorter, or copy it into the app's data folder and replay it "
                         "from there")  # fmt: skip
        elif not isinstance(parts, int) or parts < 0 or parts > max(1, self.max_bytes // MIN_PART_BYTES):
            self._refuse(client_id, message.transfer_uuid, name, f"{name}: the browser announced {parts} parts, "
                         "more than an upload of the limit needs; reload the page and upload again")  # fmt: skip
        elif busy:
            self._refuse(client_id, message.transfer_uuid, name, f"{name}: another upload to the app is still "
                         "arriving (one at a time); upload again when it is done")  # fmt: skip

    def _on_part(self, client_id: int, message: _messages.FileTransferPart) -> None:
        """Runs after viser's own handler has stored the part (or dropped it, when refused)."""
        state = self._states.get(message.transfer_uuid)
        if state is None or state.get("_evservo_button") != self._uuid:
            return
        received, declared = state["transferred_bytes"], state["total_bytes"]
        if received > min(self.max_bytes, declared):
            name = state["filename"]
            self._refuse(client_id, message.transfer_uuid, name, f"{name}: the browser sent more than the "
                         f"{declared:,} bytes it announced (or the {self.max_bytes / 2**20:g} MiB limit); "
                         "upload it again")  # fmt: skip

    def _refuse(self, client_id: int, transfer_uuid: str, name: str, reason: str) -> None:
        state = self._states.pop(transfer_uuid, None)  # viser drops the later parts of an unknown transfer
        self.refused.append(transfer_uuid)
        log.warning("%s: %s (transfer %s)", TITLE, reason, transfer_uuid)
        client = self._server.get_clients().get(client_id)
        if client is None:
            return
        total = int(state["total_bytes"]) if state and isinstance(state.get("total_bytes"), int) else 0
        try:  # end the tab's upload: the button is usable again, its progress notification goes
            connection = client._websock_connection
            connection.queue_message(_messages.FileTransferPartAck(self._uuid, transfer_uuid, total, total))
            connection.queue_message(_messages.RemoveNotificationMessage(f"upload-{transfer_uuid}"))
        except Exception:
            log.exception("could not end the refused upload in its tab")
        self._notify(client, TITLE, reason)
