"""Text blocks that keep their height while their words change, so the controls below never move.

A status line that wraps onto a second line when its text grows (a long stage-switch reason, a
longer time) pushes every control below it down by a line, under the user's pointer: a click
meant for Pause lands on Play. :func:`add_steady_markdown` adds a markdown block whose lines never
wrap: a line longer than the panel ends in an ellipsis instead, so a block of N lines is N lines
high whatever it says. It is done in the page's CSS (an empty marker element and one rule, sent
as constant HTML with no user text in it), since viser's markdown takes no style of its own.
"""

from __future__ import annotations

import viser

STEADY_CLASS = "evservo-steady"
"""The class of the empty marker element placed just before each steady block (tests look for it)."""

STYLE = (
    "<style>"
    f"div:has(> .{STEADY_CLASS}) + div p {{ white-space: nowrap; overflow: hidden; text-overflow: ellipsis; }}"
    f"div:has(> .{STEADY_CLASS}) {{ display: none; }}"
    "</style>"
)
"""One rule for the block after a marker (its paragraphs do not wrap) and one hiding the marker's own box."""


def add_steady_markdown(gui: viser.GuiApi, content: str) -> viser.GuiMarkdownHandle:
    """A markdown block right after a hidden marker, so that its lines never wrap (see the module)."""
    gui.add_html(f'<span class="{STEADY_CLASS}"></span>{STYLE}')
    return gui.add_markdown(content)
