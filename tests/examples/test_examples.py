"""Every example runs, as a user would start it, and prints what its docstring promises."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def _run(name: str, *args: str) -> str:
    proc = subprocess.run([sys.executable, str(EXAMPLES / name), *args], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return proc.stdout


def test_every_example_has_a_test():
    tested = {"headless_run.py", "pipeline_on_recording.py", "minimal_viewer.py", "sweep.py", "loop_by_hand.py"}
    assert {p.name for p in EXAMPLES.glob("*.py")} == tested


@pytest.mark.slow
def test_headless_run_prints_one_line_per_mode():
    lines = _run("headless_run.py", "--duration", "0.8", "--speed", "0.3").strip().splitlines()
    assert [ln.split()[0] for ln in lines] == ["auto", "events", "classical"]
    assert all("max error" in ln and "response" in ln for ln in lines)


@pytest.mark.slow
def test_the_loop_by_hand_commands_the_arm_once_the_robot_starts():
    lines = _run("loop_by_hand.py", "--seconds", "0.7").strip().splitlines()
    assert len(lines) == 8 and lines[-1].startswith("first command: ")
    assert all("no AVF" in ln and "|q̇| 0.000" in ln for ln in lines[:5])  # the robot waits 0.5 s
    assert all(" AVF " in ln and "|q̇| 0.000" not in ln for ln in lines[5:7])  # it moves: the arm follows
    assert 0 < int(lines[-1].split()[2]) < 100  # ms after the start (the textured top's AVF: 56–90 ms)


@pytest.mark.slow
def test_sweep_runs_a_small_grid_and_the_second_time_takes_it_from_the_cache(tmp_path):
    args = ("--out", str(tmp_path / "sweep"), "--workers", "2", "--duration", "0.7")
    first = _run("sweep.py", *args).strip().splitlines()
    assert first[0] == "4 runs: 4 finished, 0 cached, 0 failed"
    assert [ln.split()[:2] for ln in first[1:]] == [[m, v] for m in ("events", "classical") for v in ("0.3", "0.6")]
    assert all("max error" in ln for ln in first[1:])
    again = _run("sweep.py", *args).strip().splitlines()
    assert again[0] == "4 runs: 0 finished, 4 cached, 0 failed" and again[1:] == first[1:]


def test_pipeline_on_the_real_recording_finds_features(short_recording):
    out = _run("pipeline_on_recording.py", str(short_recording), "--seconds", "3")
    assert "130,114 events" in out
    assert int(out.split("packets with a valid AVF")[0].split()[-1]) > 0  # the pen moves from t ≈ 1.9 s


def test_minimal_viewer_serves_and_stops():
    out = _run("minimal_viewer.py", "--steps", "30", "--port", "0")
    assert "open http://127.0.0.1:" in out


@pytest.mark.slow
def test_the_readme_quick_start_runs():
    readme = (EXAMPLES.parent / "README.md").read_text(encoding="utf-8")
    code = readme.split("```python\n", 1)[1].split("```", 1)[0]
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert len(proc.stdout.strip().splitlines()) == 2
