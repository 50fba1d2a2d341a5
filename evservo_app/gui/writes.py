"""The app's one way to put a value into a control, and the no-echo rule.

The app writes a control only when the value in force changed from elsewhere (a preset, a scenario
load, Defaults, a rebuild, the band stage 1 placed); it never writes back the value a control just
sent: a callback that takes a control's value leaves that control alone (:meth:`Writes.received`).
:meth:`Writes.put` skips a value the control already holds, so nothing is sent for it.

One crossing remains possible: the app writes a control (say the band stage 1 placed) while a value
the user sent from it is on its way; the page then shows the app's value after its own. So when a
control's value arrives after the app wrote that control, the value in force is sent to every tab
once, but only once that control has gone quiet: :meth:`Writes.flush` (the GUI thread, at each
update) sends it when no new value came from the control since the previous update. A drag goes on
undisturbed, and the page ends on the value in force, which is the user's last one.

:attr:`Writes.count` counts the writes per control (by its uuid), for tests of the rule.
"""

from __future__ import annotations

import collections

import viser
from viser import _messages


class Writes:
    """Writes of the app into its controls (any thread; callers hold the controls' lock)."""

    def __init__(self) -> None:
        self.count: collections.Counter[str] = collections.Counter()
        self.resent: collections.Counter[str] = collections.Counter()
        self._since_input: set[str] = set()  # written by the app since its last value from the page
        self._inputs: collections.Counter[str] = collections.Counter()  # values taken from the page
        self._waiting: dict[str, tuple[viser.GuiInputHandle, int]] = {}  # to resend once quiet

    def put(self, handle: viser.GuiInputHandle, value: object) -> bool:
        """Show ``value`` in ``handle`` unless it holds it already; True when it was written."""
        if handle.value == value:
            return False
        uuid = handle._impl.uuid
        self.count[uuid] += 1
        self._since_input.add(uuid)
        handle.value = value
        return True

    def received(self, handle: viser.GuiInputHandle) -> None:
        """``handle``'s own value was taken: never write it back; when an app write may have crossed it,
        resend it once the control is quiet (:meth:`flush`)."""
        uuid = handle._impl.uuid
        self._inputs[uuid] += 1
        if uuid in self._since_input:
            self._since_input.discard(uuid)
            self._waiting[uuid] = (handle, -1)

    def flush(self) -> None:
        """Resend the value in force of each control that crossed an app write and got no new value since
        the previous call (GUI thread, once per update)."""
        for uuid, (handle, seen) in list(self._waiting.items()):
            if self._inputs[uuid] != seen:
                self._waiting[uuid] = (handle, self._inputs[uuid])  # still moving: wait for one quiet update
                continue
            del self._waiting[uuid]
            self.resent[uuid] += 1
            handle._impl.gui_api._websock_interface.queue_message(
                _messages.GuiUpdateMessage(uuid, {"value": handle.value})
            )
