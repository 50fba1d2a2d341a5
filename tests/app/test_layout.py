"""The app's layout as a test: the package docstring's module map names every module (and nothing
else), the plain logic never imports viser — not at import time, not lazily inside a function, not
for an annotation — and the subpackages import one way at run time: logic ← race ← gui (``race.gui``
is race mode's viser module)."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

from import_graph import imports_of, module_name

import evservo_app

ROOT = Path(__file__).resolve().parents[2]
APP = ROOT / "evservo_app"

GUI_MODULES = ("evservo_app.gui", "evservo_app.race.gui")
"""Where viser may be imported (beside the entry points on top)."""
PLAIN = ("evservo_app.logic", "evservo_app.race")
"""Plain logic: never viser (``evservo_app.race.gui`` excepted, see GUI_MODULES)."""
ALLOWED = {  # package → the app's packages its modules may import
    "evservo_app.logic": {"evservo_app.logic"},
    "evservo_app.race": {"evservo_app.logic", "evservo_app.race"},
    "evservo_app.race.gui": {"evservo_app.logic", "evservo_app.race", "evservo_app.gui"},
    "evservo_app.gui": {"evservo_app.logic", "evservo_app.race", "evservo_app.gui"},
}


def _name(path: Path) -> str:
    return module_name(path, ROOT)


MODULES = sorted(_name(p) for p in APP.rglob("*.py"))


def _within(name: str, prefix: str) -> bool:
    return name == prefix or name.startswith(prefix + ".")


def _is_plain(name: str) -> bool:
    return any(_within(name, p) for p in PLAIN) and not any(_within(name, g) for g in GUI_MODULES)


def _imports(path: Path, *, type_only: bool = True) -> set[str]:
    """Every module ``path`` imports at any depth (functions included), relative imports resolved;
    ``type_only=False`` leaves out the imports of ``if TYPE_CHECKING:`` blocks."""
    return imports_of(path, ROOT, run_time_only=not type_only)


def test_the_module_map_names_every_module_and_no_other():
    named = set(re.findall(r":mod:`(evservo_app(?:\.\w+)*)`", evservo_app.__doc__))
    subpackages = {m for m in MODULES if (APP / Path(*m.split(".")[1:]) / "__init__.py").is_file()}
    assert set(MODULES) - subpackages - {"evservo_app"} <= named, "not in the map: " + ", ".join(
        sorted(set(MODULES) - named - subpackages - {"evservo_app"})
    )
    assert named <= set(MODULES), "the map names modules that do not exist: " + ", ".join(sorted(named - set(MODULES)))


def test_plain_logic_never_imports_viser_not_even_lazily():
    plain = [p for p in APP.rglob("*.py") if _is_plain(_name(p))]
    assert len(plain) >= 15  # logic/ and race/ (but race.gui)
    bad = {_name(p): sorted(m for m in _imports(p) if m.split(".")[0] == "viser") for p in plain}
    assert not {k: v for k, v in bad.items() if v}


def test_importing_the_plain_logic_leaves_viser_out_of_sys_modules():
    plain = [m for m in MODULES if _is_plain(m)]
    code = "import sys\n" + "".join(f"import {m}\n" for m in plain) + "print('viser' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().splitlines()[-1] == "False"


def test_the_subpackages_import_one_way():
    def package(name: str) -> str | None:
        return max((p for p in ALLOWED if _within(name, p)), key=len, default=None)

    wrong = []
    for path in APP.rglob("*.py"):
        own = package(_name(path))
        if own is None:
            continue  # the entry points on top may import anything
        for m in _imports(path, type_only=False):  # an annotation may name a type from above
            if _within(m, "evservo_app") and m != "evservo_app":
                target = package(m)
                if target is None or (target not in ALLOWED[own] and target != own):
                    wrong.append(f"{_name(path)} imports {m}")
    assert not wrong
