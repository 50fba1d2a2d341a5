"""Lazy public names for a package's ``__init__`` (PEP 562), so importing a package stays light.

    __getattr__, __dir__, __all__ = lazy_exports(__name__, {"World": ".sim", ...})

A name is imported from its owning module (relative to the package) on first access.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable


def lazy_exports(
    package: str, owners: dict[str, str]
) -> tuple[Callable[[str], object], Callable[[], list[str]], list[str]]:
    """``(__getattr__, __dir__, __all__)`` for ``package`` whose public names live in ``owners``
    (name → module, relative like ``".sim"`` or absolute)."""

    def __getattr__(name: str):
        if name not in owners:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(owners[name], package), name)
        setattr(sys.modules[package], name, value)
        return value

    names = sorted(owners)

    def __dir__() -> list[str]:
        return names

    return __getattr__, __dir__, names
