"""Text from outside, made safe for the page: :func:`md_text` is the one way a string that the app
did not write itself (a file name, a path, a scenario name, an error message quoting input) goes
into a viser markdown element.

viser renders markdown with raw HTML passed through unsanitised (its ``rehypeRawDom``: script,
``<iframe srcdoc>``, ``<img onerror>``, ``<style>``, ``<meta http-equiv=refresh>`` all work), and
every tab that watches sees the same markdown. So such a string is shown as literal text: every
ASCII punctuation character is backslash-escaped (CommonMark §2.4: any ASCII punctuation may be
escaped and is then a literal character, so no tag, entity, link, image, emphasis, table cell or
heading can start), and line breaks and other control characters become spaces (a line break
could start a new block). The text reads exactly as given; nothing is dropped but control codes.

Notifications (``add_notification``) and GUI labels are rendered by viser as plain text, not
markdown, so they take the string as it is.
"""

from __future__ import annotations

import re
import string

_PUNCTUATION = re.compile("([" + re.escape(string.punctuation) + "])")
_CONTROL = re.compile(r"[\x00-\x1f\x7f\u2028\u2029]")


def md_text(value: object) -> str:
    """``str(value)`` as markdown that renders as exactly that text (control characters as spaces)."""
    return _PUNCTUATION.sub(r"\\\1", _CONTROL.sub(" ", str(value)))
