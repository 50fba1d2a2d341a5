"""Every ``evservo`` command the docs show holds: its subcommand exists, every ``--flag`` it names is one
of that subcommand's options, and a command line written out in full (a fenced line without placeholders) parses with
the real parser (issue 21, item 7). ``make`` targets the docs name exist in the Makefile.

Commands are read from README.md and docs/*.md: fenced code lines (a synopsis continues on the indented
lines after it) and inline code spans, each from ``evservo`` to the end of the span or line, a ``#``
comment cut off. The parser is the console script's own (:mod:`evservo_app.cli` adds ``app`` and ``clip``), built
without running anything; ``bench`` hands its arguments to :mod:`evservo.bench`, whose parser is checked
the same way.
"""

from __future__ import annotations

import argparse
import re
import shlex
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
FLAG = re.compile(r"(?<![\w-])(--[a-z][a-z0-9-]*)")
PLACEHOLDER = re.compile(r"[\[\]|…<>{}]|\.\.\.|\b[A-Z][A-Z0-9_]{1,}\b")
"""A synopsis, not a command: optional parts, alternatives, ellipses or an upper-case placeholder."""


def _commands() -> list[tuple[str, str, bool]]:
    """(where, command text, shown as a command line) for every ``evservo …`` the docs show: fenced
    lines are command lines; an inline span may be a mention (```evservo sweep``` in a sentence)."""
    out = []
    for path in DOCS:
        rel = path.relative_to(ROOT)
        lines = path.read_text(encoding="utf-8").splitlines()
        fenced, i = False, 0
        while i < len(lines):
            line = lines[i]
            if line.lstrip().startswith("```"):
                fenced = not fenced
                i += 1
                continue
            if fenced:
                m = re.match(r"\s*(?:\$ )?(evservo\s.*)", line)
                if m:
                    text = m.group(1).split(" #")[0]
                    while i + 1 < len(lines) and re.match(r"\s+\[", lines[i + 1]):  # a synopsis goes on
                        i += 1
                        text += " " + lines[i].split(" #")[0].strip()
                    out.append((f"{rel}:{i + 1}", text.strip(), True))
            else:
                for span in re.findall(r"`(evservo\s[^`]+)`", line):
                    out.append((f"{rel}:{i + 1}", span.strip(), False))
            i += 1
    return out


def _parser() -> argparse.ArgumentParser:
    from evservo.cli.main import build_parser
    from evservo_app.cli import EXTRA_COMMANDS

    return build_parser(extra_commands=EXTRA_COMMANDS)


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


def _options(p: argparse.ArgumentParser) -> set[str]:
    return {o for a in p._actions for o in a.option_strings}


def _bench_parser() -> argparse.ArgumentParser:
    from evservo.bench import build_parser

    return build_parser()


COMMANDS = _commands()


def test_the_docs_show_commands():
    subs = {text.split()[1] for _, text, _ in COMMANDS}
    assert {"run", "replay", "sweep", "reproduce", "app", "live", "stream"} <= subs, subs


@pytest.mark.parametrize("where, text, line", COMMANDS, ids=[w for w, _, _ in COMMANDS])
def test_every_documented_command_and_flag_exists(where, text, line):
    parser = _parser()
    subs = _subparsers(parser)
    words = text.split()
    if words[1].startswith("--"):  # evservo --version / --help
        assert words[1] in _options(parser), f"{where}: evservo has no option {words[1]}"
        return
    name = words[1]
    assert name in subs, f"{where}: `evservo {name}` is not a command (commands: {sorted(subs)})"
    sub = subs[name]
    known = _options(sub)
    if name == "bench":
        bench = _bench_parser()
        known |= _options(bench) | {o for p in _subparsers_or_none(bench) for o in _options(p)}
    unknown = [f for f in FLAG.findall(text) if f not in known]
    assert not unknown, f"{where}: `evservo {name}` has no option {unknown} (it has {sorted(known)})"
    if line and name != "bench" and not PLACEHOLDER.search(text):
        try:
            parser.parse_args(shlex.split(text)[1:])
        except SystemExit as exc:
            pytest.fail(f"{where}: `{text}` does not parse (exit {exc.code})")


def _subparsers_or_none(p: argparse.ArgumentParser) -> list[argparse.ArgumentParser]:
    try:
        return list(_subparsers(p).values())
    except StopIteration:
        return []


def test_every_make_target_the_docs_name_exists():
    makefile = (ROOT / "Makefile").read_text(encoding="utf-8")
    targets = set(re.findall(r"^([a-z][\w-]*):", makefile, re.M))
    named = set()
    for path in DOCS:
        for m in re.finditer(r"`make ([a-z][\w-]*)", path.read_text(encoding="utf-8")):
            named.add((path.relative_to(ROOT), m.group(1)))
        for m in re.finditer(r"^\s*make ([a-z][\w-]*)", path.read_text(encoding="utf-8"), re.M):
            named.add((path.relative_to(ROOT), m.group(1)))
    missing = sorted(f"{p}: make {t}" for p, t in named if t not in targets)
    assert named and not missing, missing
