"""Where a tab's time goes: a Chromium performance trace of the app's page (software WebGL here).

    .venv/bin/python scripts/trace_page.py --seconds 10 --scene-every 2 25 --viewport 1600x1000 800x500

For each case it starts the app (sudden start, paced, repeating), opens one tab (Debian's chromium with
the app's flags, :data:`evservo_app.measure.CHROMIUM_ARGS`), lets it run 5 s, traces ``--seconds`` s
(``devtools.timeline``, ``cc``, ``gpu`` categories) and prints, from the trace:

- frames: the page's main frames in the window (``ProxyMain::BeginMainFrame`` on ``CrRendererMain``),
  their median and worst wall time (ms);
- commit: the share of the window the page's main thread spent committing those frames (``Commit``), which
  includes waiting for the GPU process to finish the WebGL commands (the main thread can run nothing else
  meanwhile: no message, no panel image, no click);
- WebGL: the share of the window the GPU process spent executing the page's WebGL commands (``WebGL`` on
  ``CrGpuMain``: under SwiftShader, on this machine's CPU).

``--scene-every`` is the app's "3D view updates" divisor (the 3D scene moves every n-th GUI update).
Not a test: figures only. The durations are inclusive wall times of the trace's events.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

CATEGORIES = ["devtools.timeline", "disabled-by-default-devtools.timeline", "blink", "cc", "gpu", "toplevel"]


def thread_events(trace: dict) -> dict[str, list[dict]]:
    """The trace's complete events (``ph == "X"``), by thread name."""
    events = trace["traceEvents"] if isinstance(trace, dict) else trace
    names = {
        (e["pid"], e["tid"]): e["args"]["name"] for e in events if e.get("ph") == "M" and e.get("name") == "thread_name"
    }
    out: dict[str, list[dict]] = {}
    for e in events:
        if e.get("ph") == "X":
            out.setdefault(names.get((e["pid"], e["tid"]), "?"), []).append(e)
    return out


def summarise(trace: dict, window_s: float) -> dict:
    """Frames, their median and worst (ms), and the commit and WebGL shares of ``window_s``."""
    by = thread_events(trace)

    def durations_ms(thread: str, name: str) -> list[float]:
        return [e.get("dur", 0) / 1e3 for e in by.get(thread, []) if e["name"] == name]

    frames = durations_ms("CrRendererMain", "ProxyMain::BeginMainFrame")
    commit = sum(durations_ms("CrRendererMain", "Commit"))
    webgl = sum(durations_ms("CrGpuMain", "WebGL"))
    return {
        "frames": len(frames),
        "frame_median_ms": statistics.median(frames) if frames else float("nan"),
        "frame_worst_ms": max(frames) if frames else float("nan"),
        "commit_share": commit / (1e3 * window_s),
        "webgl_share": webgl / (1e3 * window_s),
    }


def trace_case(seconds: float, scene_every: int, width: int, height: int) -> dict:
    from playwright.sync_api import sync_playwright

    from evservo_app.main import default_app
    from evservo_app.measure import CHROMIUM, CHROMIUM_ARGS

    app = default_app(port=0, scenario="sudden-start", realtime=True, repeat=True, scene_every=scene_every)
    app.start()
    try:
        with sync_playwright() as p, tempfile.TemporaryDirectory() as tmp:
            browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
            page = browser.new_page(viewport={"width": width, "height": height})
            page.goto(app.url)
            page.get_by_text("Real-time factor").first.wait_for(timeout=120_000)
            time.sleep(5.0)  # past the page's first load (meshes, environment map)
            path = Path(tmp) / "trace.json"
            browser.start_tracing(page=page, path=str(path), categories=CATEGORIES)
            time.sleep(seconds)
            browser.stop_tracing()
            browser.close()
            return summarise(json.loads(path.read_text()), seconds)
    finally:
        app.stop()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=10.0, help="traced wall seconds per case")
    ap.add_argument("--scene-every", type=int, nargs="+", default=[2], help="the 3D scene moves every n-th GUI update")
    ap.add_argument("--viewport", nargs="+", default=["1600x1000"], help="tab sizes, WIDTHxHEIGHT (CSS px)")
    args = ap.parse_args()
    for view in args.viewport:
        width, height = (int(v) for v in view.lower().split("x"))
        for every in args.scene_every:
            r = trace_case(args.seconds, every, width, height)
            print(
                f"viewport {width}x{height}, 3D every {every} GUI update(s): "
                f"{r['frames']} frames in {args.seconds:g} s "
                f"(median {r['frame_median_ms']:.0f} ms, worst {r['frame_worst_ms']:.0f} ms) | page's main thread "
                f"committing {100 * r['commit_share']:.0f} % | GPU process in WebGL {100 * r['webgl_share']:.0f} %",
                flush=True,
            )


if __name__ == "__main__":
    main()
