"""Measure the app's speed by hand: GUI update rate and real-time factor, headless vs. in
the app with 0, 1 or 3 browser tabs (Debian chromium through playwright).

    .venv/bin/python -m evservo_app.measure --cycles 2 --tabs 0 1 3
    .venv/bin/python -m evservo_app.measure --race "event tracker vs frame camera" --cycles 1 --tabs 0 1

With ``--race PAIR`` both the headless figure and the app's are those of race mode (two closed loops
stepped in lockstep, :mod:`evservo_app.race.loop`).

The scenario repeats (as in the app), and a step costs very different times in its
phases (stage 3 renders the frame camera), so every figure is taken over whole
scenario cycles, from one restart to a later one. For each case: the headless loop's
real-time factor right before it, the app's (sim s per wall s), the GUI thread's push
rate, per tab the DVS image updates per second the page actually received and the age of
the snapshot it shows (:func:`snapshot_age_s`), the CPU used by the app's process and by the browser,
and the app process's resident memory (now and its peak: the browser's processes are not counted).
Runs are unpaced (as fast as possible), to compare with headless; ``--paced`` runs at real time as the app does.
The browser (software WebGL) shares this machine's CPUs with the simulation, which a
viewer on another machine would not. Not a test: figures only.
"""

from __future__ import annotations

import argparse
import os
import time

from evservo.loop import ClosedLoop, load_scenario

from .logic.runner import REPEAT_HOLD_S
from .main import default_app

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--use-gl=angle",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]
COUNT_UPDATES_JS = """(label) => {
  const text = [...document.querySelectorAll('p, div, span')].find((e) => e.textContent === label);
  const img = text && text.parentElement.querySelector('img');
  if (!img) return -1;
  let n = 0;
  const obs = new MutationObserver(() => { n += 1; });
  obs.observe(img, { attributes: true, attributeFilter: ['src'] });
  window.__countUpdates = () => { obs.disconnect(); return n; };
  let frames = 0, counting = true;
  const frame = () => { frames += 1; if (counting) requestAnimationFrame(frame); };
  requestAnimationFrame(frame);
  window.__countFrames = () => { counting = false; return frames; };
  return 0;
}"""
"""Counts, from now on, the changes of the <img> under ``label`` and the page's animation frames (the
browser's paint rate, which bounds how soon a state it received is on screen)."""


def headless_rtf(scenario: str, cycles: int, race: str | None = None) -> float:
    """Sim s per wall s of the bare loop (``race``: the race of that pair) over ``cycles`` whole runs of
    the scenario (restarted ``REPEAT_HOLD_S`` after its end, as the app's repeat does; the restarts are
    timed too)."""
    from .race.plan import LoopPlan, build_loop

    loop = ClosedLoop(load_scenario(scenario)) if race is None else build_loop(scenario, LoopPlan(race=race))
    for _ in range(30):  # warm-up (numba, caches)
        loop.step()
    loop.reset()
    t0, n = time.perf_counter(), 0
    for _ in range(cycles):
        while loop.step().sim_time_s < loop.scenario.duration_s + REPEAT_HOLD_S:
            n += 1
        n += 1
        loop.reset()
    return n * loop.dt_s / (time.perf_counter() - t0)


def _cpu_seconds(procs) -> float:
    total = 0.0
    for p in procs:
        try:
            t = p.cpu_times()
            total += t.user + t.system
        except Exception:
            pass
    return total


SHOWN_TIME_JS = r"""() => {
  const m = document.body.innerText.match(/t = ([0-9.]+) s · error/);
  return m ? parseFloat(m[1]) : null;
}"""
"""The sim time (s) the page's status line shows, or null before it shows one."""

AGE_SAMPLE_S = 0.5
"""How often (wall s) each tab's shown sim time is read for the snapshot's age: a few readings a second,
so that reading them (a round trip to the page, a layout of its text) does not load the page itself."""


def snapshot_age_s(history: list[tuple[float, float]], shown_t_s: float, wall_s: float) -> float | None:
    """How old (wall s) the state a page shows was at wall time ``wall_s``: ``wall_s`` minus the wall time at
    which the simulation last reached the sim time ``shown_t_s`` the page shows.

    ``history``: ``(wall s, sim s)`` pairs the app's simulation was seen at, in wall order; its sim time
    falls back to 0 where the scenario restarts, so the newest crossing of ``shown_t_s`` is taken (the page
    may still show the last cycle right after a restart). The crossing's wall time is interpolated between
    the two readings around it (0 when that puts it after ``wall_s``: the readings around a fresh state
    can straddle ``wall_s``). None when no reading up to ``wall_s`` brackets ``shown_t_s``."""
    for i in range(len(history) - 1, 0, -1):
        (w0, t0), (w1, t1) = history[i - 1], history[i]
        if w0 > wall_s:
            continue
        if t0 < shown_t_s <= t1:
            return max(0.0, wall_s - (w0 + (w1 - w0) * (shown_t_s - t0) / (t1 - t0)))
    return None


def _wait_restart(
    app, timeout_s: float = 120.0, pages=(), ages: list | None = None, history: list | None = None
) -> None:
    """Block until the scenario restarts (the step index drops). With ``pages``, read each one's shown sim
    time every :data:`AGE_SAMPLE_S` meanwhile and append ``(age s, the reading's round trip s)`` to ``ages``
    (the page read its text somewhere within the round trip: the age is known to ± half of it);
    ``history`` keeps the ``(wall s, sim s)`` readings of the simulation across calls."""
    history = [] if history is None else history
    last = app.runner.published.snapshot.step_index
    end = time.monotonic() + timeout_s
    next_sample = time.perf_counter() + AGE_SAMPLE_S
    while time.monotonic() < end:
        snap = app.runner.published.snapshot
        history.append((time.perf_counter(), float(snap.sim_time_s)))
        if snap.step_index < last:
            return
        last = snap.step_index
        if pages and history[-1][0] >= next_sample:
            for page in pages:
                before = time.perf_counter()
                shown = page.evaluate(SHOWN_TIME_JS)
                wall = 0.5 * (before + time.perf_counter())  # the page read its text within the round trip
                history.append((time.perf_counter(), float(app.runner.published.snapshot.sim_time_s)))
                age = None if shown is None else snapshot_age_s(history, shown, wall)
                if age is not None and ages is not None:
                    ages.append((age, time.perf_counter() - before))
            next_sample = time.perf_counter() + AGE_SAMPLE_S
        time.sleep(0.002)
    raise TimeoutError("the scenario did not restart")


def run_app(scenario: str, cycles: int, tabs: int, paced: bool, scene_every: int, race: str | None = None) -> dict:
    import psutil
    from playwright.sync_api import sync_playwright

    from .gui import panels

    app = default_app(port=0, scenario=scenario, realtime=paced, repeat=True, scene_every=scene_every)
    if race is not None:
        from .race.plan import LoopPlan

        app.plan = LoopPlan(race=race)
        app.runner.rebuild(app.controls.settings)
    app.start()
    pages, browser, pw = [], None, None
    try:
        if tabs:
            pw = sync_playwright().start()
            browser = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
            for _ in range(tabs):
                page = browser.new_page(viewport={"width": 1600, "height": 1000})
                page.goto(app.url)
                page.get_by_text("Real-time factor").wait_for(timeout=60_000)
                pages.append(page)
        procs = [p for p in psutil.Process().children(recursive=True) if "chrom" in p.name().lower()]
        me = psutil.Process()
        _wait_restart(app)
        label = panels.LABEL_EVENTS if race is None else "Race arm A · active camera"  # the race hides the former
        for page in pages:
            page.evaluate(COUNT_UPDATES_JS, label)
        t0, n0, steps0 = time.perf_counter(), app.updates, app.runner.steps_done
        own0, browser0 = _cpu_seconds([me]), _cpu_seconds(procs)
        ages: list[tuple[float, float]] = []  # (age s, round trip s) per reading
        history: list[tuple[float, float]] = []
        for _ in range(cycles):
            _wait_restart(app, pages=pages, ages=ages, history=history)
        wall = time.perf_counter() - t0
        return {
            "rtf": (app.runner.steps_done - steps0) * app.runner.dt_s / wall,
            "gui_hz": (app.updates - n0) / wall,
            "tab_hz": [page.evaluate("window.__countUpdates()") / wall for page in pages],
            "tab_fps": [page.evaluate("window.__countFrames()") / wall for page in pages],
            "ages_s": ages,
            "app_cpu": (_cpu_seconds([me]) - own0) / wall,
            "browser_cpu": (_cpu_seconds(procs) - browser0) / wall,
            "wall_s": wall,
            "rss_mib": me.memory_info().rss / 2**20,  # this process: the app (and the headless baseline before it)
        }
    finally:
        for page in pages:
            page.close()
        if browser is not None:
            browser.close()
        if pw is not None:
            pw.stop()
        app.stop()


def _peak_rss_mib() -> float:
    """This process's peak resident memory so far (MiB; Linux reports ``ru_maxrss`` in KiB)."""
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenario", default="sudden-start")
    ap.add_argument("--cycles", type=int, default=2, help="whole scenario runs per figure")
    ap.add_argument("--tabs", type=int, nargs="+", default=[0, 1, 3])
    ap.add_argument("--paced", action="store_true", help="real time, as the app runs normally")
    ap.add_argument("--scene-every", type=int, default=2, help="move the 3D scene every n-th GUI update")
    ap.add_argument("--race", default=None, help="measure race mode with this pair (evservo_app.race.loop.RACE_PAIRS)")
    args = ap.parse_args()
    print(
        f"machine: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f}; scenario {args.scenario}, "
        f"{args.cycles} cycles per figure{', paced' if args.paced else ', unpaced'}"
        + (f"; race {args.race!r}" if args.race else "")
    )
    for tabs in args.tabs:
        h = headless_rtf(args.scenario, args.cycles, args.race)  # a fresh baseline right before each case
        r = run_app(args.scenario, args.cycles, tabs, args.paced, args.scene_every, args.race)
        tab = ", ".join(f"{x:.1f}" for x in r["tab_hz"]) or "–"
        fps = ", ".join(f"{x:.1f}" for x in r["tab_fps"]) or "–"
        readings = sorted(r["ages_s"])  # (age s, round trip s): the page read its text within the round trip
        age = "–"
        if readings:
            (mid, mid_trip), (worst, worst_trip) = readings[len(readings) // 2], readings[-1]
            age = (
                f"median {mid:.2f} ± {mid_trip / 2:.2f} s, worst {worst:.2f} ± {worst_trip / 2:.2f} s "
                f"({len(readings)} readings)"
            )
        print(
            f"{tabs} tab(s): headless RTF {h:.3f} | app RTF {r['rtf']:.3f} ({100 * (r['rtf'] / h - 1):+.0f}%) | "
            f"GUI pushes {r['gui_hz']:.1f} Hz | DVS image updates received per tab {tab} Hz | "
            f"page frames per second {fps} | snapshot age at the browser {age} | "
            f"CPU app {r['app_cpu']:.2f}, browser {r['browser_cpu']:.2f} cores | "
            f"RSS {r['rss_mib']:.0f} MiB (peak {_peak_rss_mib():.0f}) | "
            f"{r['wall_s']:.1f} s | load {os.getloadavg()[0]:.2f}",
            flush=True,
        )


if __name__ == "__main__":
    main()
