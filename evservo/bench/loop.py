"""The closed loop's benchmarks: real-time factor headless and with the app's publishing, peak RSS.

- Real-time factor (sim s per wall s) of the sudden start headless in ``auto``, ``classical`` and
  ``events`` mode, stage 2 on the AVF (``evservo bench loop``: on the event tracker too), and with
  the app's snapshot publishing on: the probe the app registers as
  ``"publishing"`` (:func:`evservo.bench.register_probe`; :mod:`evservo_app.publish_probe`), so the
  core never imports the app. Without the app loaded it reports "not measured".
- Memory: peak RSS of ``evservo run sudden-start --duration 60`` (trace kept) in a fresh child
  process (its own ``VmHWM``), beside a short run.

``evservo bench loop [--duration S] [--rss-duration S]`` (part of ``make bench``) prints
them. Figures are reported, never asserted.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from . import PROBES

ROOT = Path(__file__).resolve().parents[2]


def loop_figures(duration_s: float, sources: tuple[str, ...] = ("avf",)) -> dict:
    """Headless real-time factor of the sudden start in auto, classical and events mode, with stage 2
    on each of ``sources`` (after the warm-up of :func:`evservo.runs.warmup.warm_up`: a 0.2 s run never
    reached stage 2, so the first measured run paid for loading the AVF's, the tracker's and the IBVS
    kernels from numba's cache, about 0.1 s)."""
    from ..loop import builtin
    from ..runs.run import run_scenario
    from ..runs.warmup import warm_up

    warm_up()  # numba's caches (every kernel of the loop), the renderers' first frames
    out = {"duration_s": duration_s, "modes": []}
    for mode in ("auto", "classical", "events"):
        for source in sources:
            sc = builtin("sudden-start").with_overrides(mode=mode, source=source)
            s = run_scenario(sc, duration_s=duration_s).summary
            steps = max(s["steps"], 1)
            out["modes"].append(
                {
                    "mode": mode,
                    "source": source,
                    "rtf": s["rtf"],
                    "rtf_steps_only": s["rtf_steps_only"],
                    "ms_per_step": 1e3 * s["wall_time_s"] / steps,
                    **{f"ms_{k}": 1e3 * v / steps for k, v in s["timing_s"].items()},
                }
            )
    return out


def publishing_figures(duration_s: float, scenario: str = "sudden-start") -> dict:
    """Real-time factor headless and with the app's publishing, from the app's registered probe."""
    probe = PROBES.get("publishing")
    if probe is None:
        return {
            "error": "the app's publishing probe is not loaded (run through the installed `evservo` command): "
            "not measured"
        }
    out = probe(scenario, duration_s)
    out["duration_s"], out["scenario"] = duration_s, scenario
    if "app_rtf" in out:
        out["app_over_headless"] = out["app_rtf"] / out["headless_rtf"]
    return out


_RSS_CHILD = r"""
import json, resource, sys
from evservo.loop import builtin
from evservo.runs import run_scenario, write_outputs
result = run_scenario(builtin(sys.argv[1]), duration_s=float(sys.argv[2]))
write_outputs(result, sys.argv[3], plots=False)
try:  # the child's own high-water mark: ru_maxrss would also count the parent's pages it was forked with
    kib = int(open("/proc/self/status").read().split("VmHWM:")[1].split()[0])
except (OSError, IndexError, ValueError):
    kib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(f"PEAK_RSS_KIB {kib}")
"""


def peak_rss_mib(duration_s: float, scenario: str = "sudden-start") -> dict:
    """Peak RSS (MiB) of a headless run of ``scenario`` for ``duration_s`` simulated seconds, trace and
    summary written (no plots), in a fresh child process (its ``VmHWM``: the memory high-water mark of
    the process image after ``exec``)."""
    with tempfile.TemporaryDirectory(prefix="evservo-bench-rss-") as tmp:
        t0 = time.perf_counter()
        proc = subprocess.run(
            [sys.executable, "-c", _RSS_CHILD, scenario, f"{duration_s:g}", tmp],
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=3600,
        )
        wall = time.perf_counter() - t0
        lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("PEAK_RSS_KIB ")]
        if proc.returncode != 0 or not lines:
            return {"duration_s": duration_s, "error": f"exit code {proc.returncode}: {proc.stderr.strip()[-200:]}"}
        summary = json.loads((Path(tmp) / "summary.json").read_text())
    return {
        "duration_s": duration_s,
        "peak_rss_mib": int(lines[-1].split()[1]) / 1024,
        "wall_s": wall,
        "rtf": summary["rtf"],
        "steps": summary["steps"],
        "command": f"run_scenario({scenario!r}, duration_s={duration_s:g}) + write_outputs(plots=False)",
    }


def memory_figures(rss_duration_s: float) -> dict:
    """Peak RSS of a 1 s run and of an ``rss_duration_s`` run."""
    return {"runs": [peak_rss_mib(min(1.0, rss_duration_s)), peak_rss_mib(rss_duration_s)]}


# ------------------------------------------------------------------ python -m evservo.bench loop
def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--duration", type=float, default=3.0, help="simulated seconds per real-time-factor run")
    parser.add_argument("--rss-duration", type=float, default=60.0, help="simulated seconds of the peak-RSS run")


def run(args: argparse.Namespace) -> None:
    for m in loop_figures(args.duration, sources=("avf", "tracker"))["modes"]:
        print(
            f"headless {m['mode']:9s} {m['source']:7s} RTF {m['rtf']:.2f} (steps only {m['rtf_steps_only']:.2f}), "
            f"{m['ms_per_step']:.2f} ms/step: render DVS {m['ms_render_dvs']:.2f}, "
            f"render RGB {m['ms_render_rgb']:.2f}, "
            f"physics {m['ms_physics']:.2f}, sensor {m['ms_sensor']:.2f}, pipeline {m['ms_pipeline']:.2f}, "
            f"control {m['ms_control']:.2f}"
        )
    pub = publishing_figures(args.duration)
    if "app_rtf" in pub:
        print(
            f"app publishing: RTF {pub['app_rtf']:.2f} against headless {pub['headless_rtf']:.2f} in the same process "
            f"({pub['app_over_headless']:.2f}×), GUI payload {pub['gui_updates_hz']:.1f} Hz"
        )
    else:
        print(f"app publishing: {pub.get('error')}")
    for r in memory_figures(args.rss_duration)["runs"]:
        print(
            f"peak RSS {r.get('peak_rss_mib', float('nan')):.0f} MiB for {r['duration_s']:g} simulated s "
            f"({r.get('error') or r['command']})"
        )
