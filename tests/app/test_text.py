"""Text from outside renders as that text: :func:`evservo_app.logic.text.md_text` checked against an
independent CommonMark parser (markdown-it-py, with raw HTML enabled as viser's renderer has it).

For every string, ``f"A {md_text(s)} Z"`` must render as one paragraph whose only markup is ``<p>``
and whose text is ``s`` itself (control characters as spaces): no tag, link, image, entity, emphasis
or code from the string survives as markup.
"""

from __future__ import annotations

import html

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from markdown_it import MarkdownIt

from evservo_app.logic.replay_source import ReplaySnapshot, replay_status_markdown
from evservo_app.logic.text import md_text

# The payloads a hostile upload name carried when this was found (issue: "Nothing a name can inject").
HOSTILE = [
    '<iframe srcdoc="<script>parent.alert(1)</script>">.aedat',
    "<img src=x onerror=alert(1)>.aedat",
    '<a href="javascript:alert(1)">click</a>.aedat',
    "<style>*{display:none}</style>.aedat",
    '<meta http-equiv="refresh" content="0;url=http://127.0.0.1:9/">.aedat',
    "[click](javascript:alert(1)).aedat",
    "![x](http://127.0.0.1:9/x.png).aedat",
    "<script>alert(1)</script>.aedat",
    "**bold** _em_ `code` ~~s~~ # h | a | b |.aedat",
    "&lt;img src=x onerror=alert(1)&gt;.aedat",
    "line\nbreak\r\n    <b>indented</b>.aedat",
    "back\\slash\\<b>.aedat",
    "<https://127.0.0.1:9/> www.example.com.aedat",
]

PARSER = MarkdownIt("commonmark", {"html": True}).enable(["table", "strikethrough"])


def shown(s: str) -> str:
    """What ``s`` must read as: control characters become spaces (a line break would start a block)."""
    return "".join(" " if (ord(c) < 32 or ord(c) == 127 or c in "\u2028\u2029") else c for c in s)


def check_renders_as_text(s: str) -> None:
    out = PARSER.render(f"A {md_text(s)} Z")
    assert out.startswith("<p>") and out.endswith("</p>\n"), out
    inner = out[len("<p>") : -len("</p>\n")]
    assert "<" not in inner, f"markup from {s!r} survived: {out!r}"  # markdown-it escapes text's own '<'
    assert html.unescape(inner) == f"A {shown(s)} Z", out


@pytest.mark.parametrize("name", HOSTILE)
def test_hostile_names_render_as_their_own_text(name):
    check_renders_as_text(name)


@settings(max_examples=400, deadline=None)
@given(st.text(alphabet=st.characters(blacklist_categories=("Cs",)), max_size=40).map(str.strip))
def test_any_text_renders_as_itself(s):
    # Paragraph text is whitespace-trimmed at the ends by CommonMark; md_text sits mid-line in the app.
    if not shown(s).strip():
        return
    check_renders_as_text(shown(s).strip())


def test_the_replay_status_shows_an_uploaded_name_as_text():
    name = HOSTILE[0]
    snap = ReplaySnapshot(
        sim_time_s=0.5,
        step_index=1,
        pipeline_result=None,
        pipeline_config=None,
        band_us=(5000, 60000),
        tau_b_us=None,
        event_rate_eps=None,
        replay_name=name,
        replay_duration_s=6.0,
        replay_n_events=10,
        replay_events_done=5,
    )
    out = PARSER.render(replay_status_markdown(snap, playing=True))
    assert "<iframe" not in out and "&lt;iframe" in out  # shown as text, not as an element
    assert html.unescape(out).count(name) == 1
