"""What a source file imports, read from its syntax tree: the one import walker of the layout tests
(``tests/test_layering.py`` for the core, ``tests/app/test_layout.py`` for the app)."""

from __future__ import annotations

import ast
from pathlib import Path


def module_name(path: Path, root: Path) -> str:
    """The dotted module name of ``path`` (a package's ``__init__.py`` is the package) below ``root``."""
    parts = list(path.relative_to(root).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _type_checking_nodes(tree: ast.Module) -> set[ast.AST]:
    """The nodes inside ``if TYPE_CHECKING:`` blocks (annotations only, never run)."""
    out: set[ast.AST] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and isinstance(node.test, ast.Name) and node.test.id == "TYPE_CHECKING":
            out.update(n for stmt in node.body for n in ast.walk(stmt))
    return out


def _is_module(name: str, root: Path) -> bool:
    base = root / Path(*name.split("."))
    return base.with_suffix(".py").is_file() or (base / "__init__.py").is_file()


def imports_of(path: Path, root: Path, *, run_time_only: bool = False) -> set[str]:
    """Every module ``path`` imports, at any depth of its code (functions included), relative imports
    resolved; ``from pkg import sub`` counts as ``pkg.sub`` when ``sub`` is a module under ``root``.
    ``run_time_only`` leaves out the imports of ``if TYPE_CHECKING:`` blocks."""
    name = module_name(path, root)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    tree = ast.parse(path.read_text(encoding="utf-8"))
    skip = _type_checking_nodes(tree) if run_time_only else set()
    out: set[str] = set()
    for node in ast.walk(tree):
        if node in skip:
            continue
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            for a in node.names:
                sub = f"{mod}.{a.name}"
                out.add(sub if _is_module(sub, root) else mod)
    return out
