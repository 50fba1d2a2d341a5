"""A word when text typed into a number box vanishes.

The number boxes beside viser's sliders (Mantine ``NumberInput``) silently swallow any character
that cannot be part of a number: typing ``abc`` or ``12x`` shows nothing and sends nothing, so
the server cannot answer. :func:`install` sends the page a small script (once; viser replays it
to every tab that connects later) that watches keys and pastes in those boxes and, for a
character that is not part of a number, shows for :data:`HINT_MS` a hint under the box:
``"x" is not part of a number …; the value in force is kept``. Numbers out of range are still
refused by the server with a notification (:mod:`evservo_app.gui.controls`).
"""

from __future__ import annotations

import viser
from viser import _messages

HINT_MS = 3000
"""How long the hint stays (ms; a reading time, an assumption). A page may set ``window.__evservoHintMs``
instead (the browser tests do, since a software-rendered page can take seconds per screenshot)."""
HINT_ID = "evservo-number-hint"
"""The hint element's id in the page (tests look for it)."""

SCRIPT = """
(() => {
  if (window.__evservoNumberHint) return;
  window.__evservoNumberHint = true;
  const allowed = /^[0-9.\\-]$/;
  const numeric = /^\\s*-?[0-9]*\\.?[0-9]*\\s*$/;
  const isNumberBox = (t) =>
    t instanceof HTMLInputElement && t.type !== "hidden" && t.closest(".mantine-NumberInput-root") !== null;
  const show = (input, text) => {
    let tip = document.getElementById("__ID__");
    if (!tip) {
      tip = document.createElement("div");
      tip.id = "__ID__";
      tip.setAttribute("role", "alert");
      Object.assign(tip.style, {
        position: "fixed", zIndex: "10000", background: "#c92a2a", color: "white", padding: "4px 8px",
        borderRadius: "4px", font: "12px sans-serif", maxWidth: "260px", pointerEvents: "none",
      });
      document.body.appendChild(tip);
    }
    const r = input.getBoundingClientRect();
    tip.textContent = `"${text}" is not part of a number: type digits, a point or a minus (e.g. 12.5); ` +
      "the value in force is kept";
    tip.style.left = `${Math.max(4, Math.min(r.left - 200, window.innerWidth - 270))}px`;
    tip.style.top = `${r.bottom + 4}px`;
    tip.style.display = "block";
    clearTimeout(tip._evservoTimer);
    tip._evservoTimer = setTimeout(() => { tip.style.display = "none"; }, window.__evservoHintMs || __MS__);
  };
  document.addEventListener("keydown", (e) => {
    if (!isNumberBox(e.target) || e.ctrlKey || e.metaKey || e.altKey || e.key.length !== 1) return;
    if (!allowed.test(e.key)) show(e.target, e.key);
  }, true);
  document.addEventListener("paste", (e) => {
    if (!isNumberBox(e.target)) return;
    const text = (e.clipboardData || window.clipboardData).getData("text");
    if (!numeric.test(text)) show(e.target, text.slice(0, 40));
  }, true);
})();
""".replace("__ID__", HINT_ID).replace("__MS__", str(HINT_MS))


def install(server: viser.ViserServer) -> None:
    """Send the script to every tab of ``server``, now and on connect (a persistent viser message)."""
    server.gui._websock_interface.queue_message(_messages.RunJavascriptMessage(source=SCRIPT))
