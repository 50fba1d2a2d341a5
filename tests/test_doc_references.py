"""Every reference the docs make resolves: the Sphinx roles (``:mod:``, ``:class:``, ``:func:``,
``:meth:``, ``:data:``, ``:attr:``, ``:exc:``) in the docstrings and comments of ``evservo/`` and
``evservo_app/``, and every repository path (``evservo/...py``, ``tests/...py``, ``docs/...md``,
``scripts/...``, …) named there or in ``README.md`` and ``docs/*.md``.

A role's target resolves as Sphinx would look for it: a leading ``~`` is dropped; ``.name`` is
relative to the file's package; a plain name is tried in the enclosing class, then the file's module
(including what it imports), then as an absolute dotted path. An attribute set in ``__init__``
(``self.name = …``) or a dataclass field counts as an attribute of its class. A path resolves when the
file or folder exists in the repository (``*`` as a glob: at least one match).

A failure lists each unresolved reference as ``file:line: :role:`target` (why)``.
"""

from __future__ import annotations

import ast
import dataclasses
import importlib
import importlib.util
import inspect
import io
import re
import tokenize
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("evservo", "evservo_app")
MARKDOWN = ("README.md", "docs/*.md")
ROLE = re.compile(r":(mod|class|func|meth|data|attr|exc|obj):`([^`]+)`")
PATH = re.compile(r"(?<![\w./-])((?:evservo|evservo_app|tests|docs|scripts|examples|assets)/[\w./*-]*[\w*/])(?![\w(])")
"""A repository path: one of the top folders, then path characters; ends before punctuation."""
PENDING: dict[str, str] = {}
"""Known unresolved references in files another branch is rewriting (``file: target`` → why it is left).
Remove an entry once that branch has landed: the test fails when an entry no longer fails."""


@dataclasses.dataclass(frozen=True)
class Ref:
    file: str
    line: int
    text: str
    role: str | None  # None: a repository path
    module: str | None  # the dotted module the text sits in (Python files)
    cls: str | None  # the enclosing class, when inside one

    def where(self) -> str:
        target = self.text if self.role is None else f":{self.role}:`{self.text}`"
        return f"{self.file}:{self.line}: {target}"


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _texts_of_python(path: Path) -> list[tuple[int, str, str | None]]:
    """(first line, text, enclosing class) of every docstring and comment of a Python file."""
    source = path.read_text(encoding="utf-8")
    out: list[tuple[int, str, str | None]] = []

    def visit(node, cls):
        for child in ast.iter_child_nodes(node):
            inner = child.name if isinstance(child, ast.ClassDef) else cls
            if (
                isinstance(child, ast.Expr)
                and isinstance(child.value, ast.Constant)
                and isinstance(child.value.value, str)
            ):
                out.append((child.lineno, child.value.value, cls))
            visit(child, inner)

    visit(ast.parse(source), None)
    for tok in tokenize.generate_tokens(io.StringIO(source).readline):
        if tok.type == tokenize.COMMENT:
            out.append((tok.start[0], tok.string, None))
    return out


def collect() -> list[Ref]:
    refs: list[Ref] = []
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            rel, module = str(path.relative_to(ROOT)), _module_name(path)
            for line, text, cls in _texts_of_python(path):
                for m in ROLE.finditer(text):
                    refs.append(Ref(rel, line + text.count("\n", 0, m.start()), m.group(2), m.group(1), module, cls))
                for m in PATH.finditer(text):
                    refs.append(Ref(rel, line + text.count("\n", 0, m.start()), m.group(1), None, module, cls))
    for pattern in MARKDOWN:
        for path in sorted(ROOT.glob(pattern)):
            rel = str(path.relative_to(ROOT))
            for n, text in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
                refs += [Ref(rel, n, m.group(1), None, None, None) for m in PATH.finditer(text)]
                refs += [Ref(rel, n, m.group(2), m.group(1), None, None) for m in ROLE.finditer(text)]
    return refs


def _is_module(name: str) -> bool:
    try:
        return importlib.util.find_spec(name) is not None
    except (ImportError, ValueError):
        return False


def _instance_attribute(cls, name: str) -> bool:
    """``name`` is a dataclass field of ``cls`` or assigned as ``self.name`` in its source."""
    if dataclasses.is_dataclass(cls) and name in {f.name for f in dataclasses.fields(cls)}:
        return True
    try:
        source = inspect.getsource(cls)
    except (OSError, TypeError):
        return False
    return re.search(rf"\bself\.{re.escape(name)}\s*(:[^=\n]+)?=[^=]", source) is not None


def _lookup(dotted: str) -> str | None:
    """None when ``dotted`` names a module or an object in one; else why not."""
    parts = dotted.split(".")
    for cut in range(len(parts), 0, -1):
        module = ".".join(parts[:cut])
        if not _is_module(module):
            continue
        rest = parts[cut:]
        if not rest:
            return None
        if module.endswith("__main__"):
            return f"{module} is a __main__ module; name it, not its contents"
        obj = importlib.import_module(module)
        for i, part in enumerate(rest):
            if hasattr(obj, part):
                obj = getattr(obj, part)
            elif inspect.isclass(obj) and i == len(rest) - 1 and _instance_attribute(obj, part):
                return None
            else:
                return f"{'.'.join([module, *rest[:i]])} has no attribute {part!r}"
        return None
    return f"no module {parts[0]!r}" if len(parts) == 1 else f"no module {'.'.join(parts[:-1])!r} or above"


def resolve(ref: Ref) -> str | None:
    """None when ``ref`` resolves; else why not."""
    if ref.role is None:
        return None if list(ROOT.glob(ref.text.rstrip("/"))) else "no such file or folder in the repository"
    target = ref.text.split("<")[-1].rstrip(">").strip() if "<" in ref.text else ref.text
    target = re.sub(r"\s+", "", target).lstrip("~").removesuffix("()")  # a target wrapped over two lines
    if target.startswith("."):
        if ref.module is None:
            return "a relative target outside a Python file"
        package = ref.module if ref.file.endswith("__init__.py") else ref.module.rpartition(".")[0]
        return _lookup(package + target)
    candidates = [target]
    if ref.module is not None:
        if ref.cls is not None:
            candidates.insert(0, f"{ref.module}.{ref.cls}.{target}")
        candidates.insert(-1, f"{ref.module}.{target}")
    reasons = [_lookup(c) for c in candidates]
    if None in reasons:
        return None
    return "; ".join(f"{c}: {r}" for c, r in zip(candidates, reasons))


REFS = collect()


def test_the_collector_finds_what_it_should():
    roles = {r.role for r in REFS}
    assert {"mod", "class", "func", "meth", "data"} <= roles
    assert sum(r.role is None for r in REFS) > 50 and len(REFS) > 500


def test_every_reference_in_the_docs_resolves():
    failed = {}
    for ref in REFS:
        why = resolve(ref)
        if why is not None:
            failed.setdefault(f"{ref.file}: {ref.text}", []).append(f"{ref.where()} ({why})")
    pending_done = sorted(key for key in PENDING if key not in failed)
    lines = [line for key, found in sorted(failed.items()) if key not in PENDING for line in found]
    message = "\n".join(lines)
    if pending_done:
        message += "\nresolved now, remove from PENDING in tests/test_doc_references.py: " + ", ".join(pending_done)
    assert not lines and not pending_done, f"{len(lines)} unresolved reference(s):\n{message}"


@pytest.mark.parametrize(
    "text, role, ok",
    [
        ("evservo.loop.ClosedLoop", "class", True),
        ("evservo.loop.ClosedLoop.step", "meth", True),
        ("evservo.loop.servo.Servo.qdot_applied", "attr", True),
        ("evservo.control.arm.ArmDriveConfig", "class", False),
        ("~evservo.control.arm_drive.ArmDriveConfig", "class", True),
        ("evservo/loop/servo.py", None, True),
        ("tests/nowhere.py", None, False),
        ("evservo/world/*.py", None, True),
    ],
)
def test_the_resolver_tells_a_good_reference_from_a_stale_one(text, role, ok):
    assert (resolve(Ref("x.md", 1, text, role, None, None)) is None) is ok
