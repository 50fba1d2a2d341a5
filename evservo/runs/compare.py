"""Modes against each other over speeds: one row per run, the aligned table, and its files.

A row holds :data:`TABLE_KEYS` of a run's summary (units in the names: m/s, px, s) and its gains.
:func:`write_compare` writes ``compare.json``, ``compare.csv`` and ``compare.png`` atomically.
"""

from __future__ import annotations

import json
from pathlib import Path

from ..control.stages import MODES
from ..io.atomic import atomic_write
from .plots import plot_compare
from .run import run_scenario

TABLE_KEYS = ("speed_m_s", "mode", "lost", "max_error_px", "rms_error_px", "response_latency_s", "stage_switch_times_s")
"""The summary keys a comparison row keeps (the CSV leaves out the switch times)."""


def compare_row(scenario, speed_m_s: float) -> dict:
    """Run ``scenario`` headless (its speed already set to ``speed_m_s``) and keep the table's figures."""
    s = run_scenario(scenario, speed_m_s=speed_m_s).summary
    return {k: s[k] for k in TABLE_KEYS} | {
        "lambda_per_s": s["lambda_per_s"],
        "lambda_classical_per_s": s["lambda_classical_per_s"],
    }


def format_table(rows: list[dict]) -> str:
    """The comparison as an aligned text table (one row per speed, one column group per mode)."""
    modes = sorted({r["mode"] for r in rows}, key=list(MODES).index)
    speeds = sorted({r["speed_m_s"] for r in rows})
    by = {(r["speed_m_s"], r["mode"]): r for r in rows}
    head = "speed m/s | " + " | ".join(f"{m:^30}" for m in modes)
    sub = "          | " + " | ".join(f"{'lost':>5} {'max px':>7} {'rms px':>7} {'lat ms':>7}" for _ in modes)
    lines = [head, sub, "-" * len(sub)]
    for v in speeds:
        cells = []
        for m in modes:
            r = by.get((v, m))
            if r is None:
                cells.append(" " * 30)
                continue
            lat = "-" if r["response_latency_s"] is None else f"{1000 * r['response_latency_s']:.0f}"
            cells.append(
                f"{'yes' if r['lost'] else 'no':>5} {r['max_error_px']:7.1f} {r['rms_error_px']:7.1f} {lat:>7}"
            )
        lines.append(f"{v:9.2f} | " + " | ".join(cells))
    return "\n".join(lines)


def write_compare(rows: list[dict], out_dir: Path | str) -> list[Path]:
    """``compare.json``, ``compare.csv`` and ``compare.png`` in ``out_dir``; returns their paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    with atomic_write(out / "compare.json") as tmp:
        tmp.write_text(json.dumps(rows, indent=2) + "\n")
    keys = TABLE_KEYS[:-1]
    lines = [",".join(keys)] + [",".join("" if r[k] is None else str(r[k]) for k in keys) for r in rows]
    with atomic_write(out / "compare.csv") as tmp:
        tmp.write_text("\n".join(lines) + "\n")
    return [out / "compare.json", out / "compare.csv", plot_compare(rows, out / "compare.png")]
