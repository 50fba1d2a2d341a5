"""How every error of the app reaches a person: a notification in a tab and a line in the server log.

One signature everywhere, :data:`Notify` — ``notify(client, title, body)`` where ``client`` is the
viser client (tab) that caused it, or ``None`` for every open tab. The sim thread
(:class:`evservo_app.logic.runner.SimRunner`), the control callbacks and the replay loader all report
through it. :func:`guarded` wraps a GUI callback so that no exception ever escapes into viser's
event loop (where it would only be printed, never shown): a ``ValueError`` is bad input, shown as
it is; anything else is logged with its traceback and shown with its type.

:class:`Notifier` is the app's sink: it logs, throttles repeats of one title when asked, and sends
the notification to the tab (or to all tabs). A tab that closed meanwhile is skipped.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Awaitable, Callable
from typing import Any

log = logging.getLogger("evservo.app")

Notify = Callable[[Any, str, str], None]
"""``notify(client, title, body)``: ``client`` is who asked (a viser ``ClientHandle``), ``None`` for everyone."""

NOTE_SECONDS = 8.0
"""How long a notification stays open before it closes by itself (s; a reading time, an assumption)."""


def describe(exc: BaseException) -> str:
    """The text of ``exc`` for a person: the message of a ``ValueError`` or ``RuntimeError`` (written for
    people here), else the type and message (a ``KeyError: 'x'`` says little without its type)."""
    text = str(exc).strip()
    if isinstance(exc, (ValueError, RuntimeError)) and text:
        return text
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def guarded(notify: Notify, what: str, fn: Callable[[Any], Any]) -> Callable[[Any], Awaitable[None]]:
    """An ``async`` viser callback running ``fn(event.client)``; any exception becomes a notification
    titled ``Cannot <what>`` in the tab that sent the event (and a log line)."""

    async def callback(event: Any) -> None:
        client = getattr(event, "client", None)
        try:
            out = fn(client)
            if hasattr(out, "__await__"):
                await out
        except ValueError as exc:
            notify(client, f"Cannot {what}", describe(exc))
        except Exception as exc:
            log.exception("%s failed", what)
            notify(client, f"Cannot {what}", describe(exc))

    return callback


class Notifier:
    """The app's :data:`Notify`: a log line, then a notification in ``client``'s tab (``None``: every tab
    of ``server``). ``throttle_s`` drops a repeat of the same title within that many seconds."""

    def __init__(self, server: Any) -> None:
        self._server = server
        self._last: dict[str, float] = {}
        self.sent = 0  # notifications delivered to a tab (for tests and the soak)

    def __call__(self, client: Any, title: str, body: str, *, throttle_s: float = 0.0) -> None:
        log.warning("%s: %s", title, body)
        now = time.monotonic()
        if throttle_s and now - self._last.get(title, -1e9) < throttle_s:
            return
        self._last[title] = now
        clients = [client] if client is not None else list(self._server.get_clients().values())
        for c in clients:
            try:
                c.add_notification(title, body, color="red", auto_close_seconds=NOTE_SECONDS)
                self.sent += 1
            except Exception:  # a tab that closed meanwhile, or a fake client in a test
                log.exception("could not notify a client")
