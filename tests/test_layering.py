"""The architecture as a test: imports go one way, down the loop, with no cycles, and the core never
imports the GUI layer (viser, evservo_app), not even lazily inside a function.

Layers, lowest first (a package may import only what it lists)::

    events, images, axis, _lazy         the event dtype; colour → intensity; axis confidence; lazy exports
    io, world, sensor, pipeline         event files; the simulated world; the DVS model; the event pipeline
    control                             IBVS, arm, kinematics, classical features, stages, s_d (uses world's assets)
    loop                                the closed loop, its settings and scenarios
    runs                                headless runs, comparisons, sweeps on Dask, replay, plots
    bench                               every benchmark
    reproduce                           the paper's experiments and the report (its benchmark section uses bench)
    cli                                 the command line
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from import_graph import imports_of, module_name

ROOT = Path(__file__).resolve().parents[1]
CORE = ROOT / "evservo"

BASE = {"events", "images", "axis", "_lazy"}
ALLOWED = {
    "evservo": BASE,
    "events": set(),
    "images": set(),
    "axis": set(),
    "_lazy": set(),
    "io": BASE,
    "world": BASE,
    "sensor": BASE,
    "pipeline": BASE,
    "control": BASE | {"world"},
    "loop": BASE | {"world", "sensor", "pipeline", "control"},
    "runs": BASE | {"io", "world", "sensor", "pipeline", "control", "loop"},
    "bench": BASE | {"io", "world", "sensor", "pipeline", "control", "loop", "runs"},
    "reproduce": BASE | {"io", "world", "sensor", "pipeline", "control", "loop", "runs", "bench"},
    "cli": BASE | {"io", "world", "sensor", "pipeline", "control", "loop", "runs", "bench", "reproduce"},
}
GUI = ("viser", "evservo_app")


def _module_name(path: Path) -> str:
    return module_name(path, ROOT)


def _imports(path: Path) -> set[str]:
    """Every module ``path`` imports, at any depth of its code (functions included), resolved."""
    return imports_of(path, ROOT)


def _graph() -> dict[str, set[str]]:
    return {
        _module_name(f): {m for m in _imports(f) if m == "evservo" or m.startswith("evservo.")}
        for f in CORE.rglob("*.py")
    }


def _layer(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "evservo"


def test_every_package_imports_only_the_layers_below_it():
    graph = _graph()
    assert set(ALLOWED) >= {_layer(m) for m in graph}, "a new package needs its place in ALLOWED (and the docstring)"
    wrong = sorted(
        f"{m} imports {t}"
        for m, targets in graph.items()
        for t in targets
        if _layer(t) != _layer(m) and _layer(t) not in ALLOWED[_layer(m)]
    )
    assert wrong == []


def test_no_import_cycles_between_modules():
    """Tarjan's strongly connected components over the module graph; a package's ``__init__`` importing
    its own children is how packages work and is left out."""
    graph = {m: {t for t in ts if not m.startswith(t + ".")} for m, ts in _graph().items()}
    index, low, stack, on, cycles = {}, {}, [], set(), []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                cycles.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    assert cycles == []


def test_core_sources_never_import_the_gui_layer():
    offenders = sorted(
        f"{_module_name(f)} imports {m}" for f in CORE.rglob("*.py") for m in _imports(f) if m.split(".")[0] in GUI
    )
    assert offenders == []


def test_the_layering_check_catches_an_upward_import(tmp_path, monkeypatch):
    """The checker itself: a world module importing the loop is reported."""
    bad = CORE / "world" / "_layering_probe.py"
    bad.write_text("from ..loop import ClosedLoop\n")
    try:
        graph = _graph()
        assert "evservo.loop" in graph["evservo.world._layering_probe"]
        assert "loop" not in ALLOWED["world"]
    finally:
        bad.unlink()


def test_a_headless_run_leaves_viser_and_the_app_out():
    code = (
        "import sys, evservo\nfrom evservo.loop import builtin\nfrom evservo.runs import run_scenario\n"
        "run_scenario(builtin('sudden-start'), duration_s=0.05)\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] in ('viser', 'evservo_app')))"
    )
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True).stdout
    assert out.strip().splitlines()[-1] == "[]"
