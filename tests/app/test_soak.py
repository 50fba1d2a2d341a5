"""The soak (scripts/soak.py): its verdict on made-up samples, and a one-minute soak of the real app
with three tabs (CI's share of `make soak`, which runs 30 minutes)."""

from __future__ import annotations

import csv
import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SPEC = importlib.util.spec_from_file_location("soak", ROOT / "scripts" / "soak.py")
soak = importlib.util.module_from_spec(SPEC)
SPEC.loader.exec_module(soak)


def rows(rss, stale=None):
    stale = stale or [0] * len(rss)
    return [
        {"t_s": 30.0 * i, "rss_mib": r, "stale_tabs": s, "tab1_fresh_s": 1.0, "tab2_fresh_s": 1.0, "tab3_fresh_s": 1.0}
        for i, (r, s) in enumerate(zip(rss, stale))
    ]


def test_the_verdict_passes_a_flat_soak_and_names_each_kind_of_failure():
    assert soak.judge(rows([300, 400, 401, 405]), 3, 30, []) == []  # growth before the warm-up does not count
    assert "grew 12.5 %" in soak.judge(rows([300, 400, 420, 450]), 3, 30, [])[0]
    assert "1 tab(s) stale at 60.0 s" in soak.judge(rows([400, 400, 400], stale=(0, 0, 1)), 3, 30, [])[0]
    assert soak.judge(rows([400, 400, 400]), 3, 30, ["ERROR evservo.app: boom"]) == [
        "server log: ERROR evservo.app: boom"
    ]
    assert "no two samples after the 30 s warm-up" in soak.judge(rows([400]), 3, 30, [])[0]


@pytest.mark.browser
@pytest.mark.timeout(600)
def test_a_one_minute_soak_with_three_tabs_passes(tmp_path):
    from browser_util import chromium_or_skip

    chromium_or_skip()
    out = tmp_path / "soak"
    argv = [sys.executable, str(ROOT / "scripts" / "soak.py"), "--duration", "60", "--tabs", "3"]
    proc = subprocess.run(
        [*argv, "--sample-s", "10", "--warmup-s", "20", "--out", str(out)], capture_output=True, text=True, timeout=500
    )
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    with open(out / "soak.csv") as f:
        table = list(csv.DictReader(f))
    assert len(table) >= 4 and {"rss_mib", "rtf", "tab3_fresh_s", "stale_tabs"} <= set(table[0])
    assert (out / "soak.png").stat().st_size > 10_000 and "soak passed" in proc.stdout
