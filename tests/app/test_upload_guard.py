"""Uploads are refused as they arrive: on the declared size, on the bytes received, or while another
is arriving — the messages go through the installed viser's own upload handlers, so a change in
viser's bookkeeping fails here."""

from __future__ import annotations

import asyncio

import pytest
import viser
from viser import _messages

from evservo_app.gui.upload_guard import TITLE, UploadGuard

LIMIT = 4 * 2**20
PART = 512 * 1024  # viser's client sends 512 KiB parts


class FakeConnection:
    def __init__(self) -> None:
        self.sent: list = []

    def queue_message(self, message) -> None:
        self.sent.append(message)


class FakeClient:
    def __init__(self) -> None:
        self.notes: list[tuple[str, str]] = []
        self._websock_connection = FakeConnection()

    def add_notification(self, title, body, **kwargs) -> None:
        self.notes.append((title, body))


@pytest.fixture
def setup(monkeypatch):
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    button = server.gui.add_upload_button("Upload a recording")
    uploads = []
    button.on_upload(lambda event: uploads.append(button.value))
    client = FakeClient()
    monkeypatch.setattr(server, "get_clients", lambda: {7: client, 8: FakeClient()})
    notes = []
    guard = UploadGuard(server, button, LIMIT, lambda c, title, body: (notes.append((title, body)), c.notes.append(1)))
    yield server, button, guard, client, notes
    server.stop()


def send(server, message, client_id: int = 7) -> None:
    """Deliver ``message`` as if it came from the page: every registered handler, on viser's event loop."""
    coro = server.gui._websock_interface._handle_incoming_message(client_id, message)
    asyncio.run_coroutine_threadsafe(coro, server.get_event_loop()).result(10)


def start(button, transfer: str, size: int, parts: int | None = None, name: str = "rec.aedat"):
    n = -(-size // PART) if parts is None else parts
    return _messages.FileTransferStartUpload(button._impl.uuid, transfer, name, "", n, size)


def part(button, transfer: str, index: int, nbytes: int = PART):
    return _messages.FileTransferPart(button._impl.uuid, transfer, index, bytes(nbytes))


def test_an_upload_declared_over_the_limit_is_refused_before_any_part(setup):
    server, button, guard, client, notes = setup
    send(server, start(button, "t1", 200 * 10**6, name="huge.aedat"))
    assert guard.refused == ["t1"] and "t1" not in server.gui._current_file_upload_states
    assert (
        notes == [(TITLE, notes[0][1])]
        and "huge.aedat is 190.7 MiB, more than the upload limit of 4 MiB" in notes[0][1]
    )
    kinds = [type(m).__name__ for m in client._websock_connection.sent]
    assert kinds == ["FileTransferPartAck", "RemoveNotificationMessage"]  # the tab's upload is ended
    for i in range(20):  # the parts the browser still sends are dropped, not buffered
        send(server, part(button, "t1", i))
    assert server.gui._current_file_upload_states == {}


def test_a_client_that_lies_about_its_size_is_stopped_at_the_limit(setup):
    server, button, guard, client, notes = setup
    send(server, start(button, "t2", 1000, parts=LIMIT // PART + 4))  # announces 1000 bytes
    send(server, part(button, "t2", 0))  # sends 512 KiB in the first part
    assert guard.refused == ["t2"] and "more than the 1,000 bytes it announced" in notes[-1][1]
    assert "t2" not in server.gui._current_file_upload_states


def test_a_million_tiny_parts_are_refused_up_front(setup):
    server, button, guard, client, notes = setup
    send(server, start(button, "t3", LIMIT, parts=LIMIT))
    assert guard.refused == ["t3"] and "announced 4194304 parts" in notes[-1][1]


def test_one_upload_at_a_time(setup):
    server, button, guard, client, notes = setup
    send(server, start(button, "a", 2 * PART))
    send(server, part(button, "a", 0))
    send(server, start(button, "b", PART), client_id=8)
    assert guard.refused == ["b"] and "another upload to the app is still arriving" in notes[-1][1]
    send(server, part(button, "a", 1))  # the first one completes
    assert server.gui._current_file_upload_states == {} and button.value.content == bytes(2 * PART)


def test_an_upload_within_the_limit_arrives_whole(setup):
    server, button, guard, client, notes = setup
    size = LIMIT - 10
    send(server, start(button, "ok", size))
    n = -(-size // PART)
    for i in range(n):
        send(server, part(button, "ok", i, PART if i < n - 1 else size - (n - 1) * PART))
    assert guard.refused == [] and notes == []
    assert button.value.name == "rec.aedat" and len(button.value.content) == size


def test_uploads_to_other_buttons_are_left_alone(setup):
    server, button, guard, client, notes = setup
    other = server.gui.add_upload_button("Other")
    send(server, _messages.FileTransferStartUpload(other._impl.uuid, "o", "big.bin", "", 1000, 10 * LIMIT))
    assert guard.refused == [] and "o" in server.gui._current_file_upload_states
