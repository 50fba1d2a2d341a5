"""scripts/trace_page.py's reading of a Chromium trace, on a worked-out trace (the figures it prints in
docs/results.md come from this reading)."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SPEC = importlib.util.spec_from_file_location("trace_page", ROOT / "scripts" / "trace_page.py")
trace_page = importlib.util.module_from_spec(SPEC)
SPEC.loader.exec_module(trace_page)


def _thread(pid, tid, name):
    return {"ph": "M", "name": "thread_name", "pid": pid, "tid": tid, "args": {"name": name}}


def _event(pid, tid, name, ts_us, dur_us):
    return {"ph": "X", "name": name, "pid": pid, "tid": tid, "ts": ts_us, "dur": dur_us}


def test_frames_commit_and_webgl_shares_of_a_worked_out_trace():
    renderer, gpu, other = (1, 10), (2, 20), (1, 11)
    events = [
        _thread(*renderer, "CrRendererMain"),
        _thread(*gpu, "CrGpuMain"),
        _thread(*other, "Compositor"),
        # three frames: 100, 300 and 200 ms, each committing for 80, 250, 150 ms
        _event(*renderer, "ProxyMain::BeginMainFrame", 0, 100_000),
        _event(*renderer, "Commit", 10_000, 80_000),
        _event(*renderer, "ProxyMain::BeginMainFrame", 200_000, 300_000),
        _event(*renderer, "Commit", 220_000, 250_000),
        _event(*renderer, "ProxyMain::BeginMainFrame", 600_000, 200_000),
        _event(*renderer, "Commit", 610_000, 150_000),
        # the GPU process in WebGL for 400 ms; a WebGL event on another thread does not count
        _event(*gpu, "WebGL", 0, 150_000),
        _event(*gpu, "WebGL", 200_000, 250_000),
        _event(*other, "WebGL", 0, 900_000),
        _event(*other, "ProxyMain::BeginMainFrame", 0, 900_000),
        {"ph": "B", "name": "Commit", "pid": 1, "tid": 10, "ts": 0},  # begin/end pairs are not read
    ]
    r = trace_page.summarise({"traceEvents": events}, window_s=2.0)
    assert r["frames"] == 3
    assert math.isclose(r["frame_median_ms"], 200.0) and math.isclose(r["frame_worst_ms"], 300.0)
    assert math.isclose(r["commit_share"], (80 + 250 + 150) / 2000)
    assert math.isclose(r["webgl_share"], (150 + 250) / 2000)
    # a trace in Chromium's other layout (a bare list of events) reads the same
    assert trace_page.summarise(events, window_s=2.0) == r


def test_a_trace_without_frames_gives_no_frame_figures():
    r = trace_page.summarise({"traceEvents": [_thread(1, 10, "CrRendererMain")]}, window_s=1.0)
    assert r["frames"] == 0 and math.isnan(r["frame_median_ms"]) and r["commit_share"] == 0.0
