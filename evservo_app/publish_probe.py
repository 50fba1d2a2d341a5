"""The app's publishing probe: the real-time factor of a scenario headless and with the app's snapshot
publishing on, without a server.

    python -m evservo_app.publish_probe SCENARIO DURATION_S      (prints one JSON line)

The app's sim thread (:class:`evservo_app.logic.runner.SimRunner`, unpaced) runs beside a GUI thread that
builds the app's payload at 25 Hz (``evservo_app.logic.view.view_of`` and ``evservo_app.logic.images.render_*``,
PNG/JPEG encoded as viser sends them). It lives in the app because it drives the app's code; the
installed ``evservo`` command registers :func:`measure` with :func:`evservo.bench.register_probe` as
``"publishing"``, so ``evservo bench loop`` and ``evservo reproduce`` report it while the core never
imports the app.
"""

import json
import sys
import threading
import time

import cv2
import numpy as np

from evservo.loop import ClosedLoop, load_scenario
from evservo_app.logic.images import render_clusters, render_events, render_rgb
from evservo_app.logic.runner import SimRunner
from evservo_app.logic.scenarios import default_settings
from evservo_app.logic.view import view_of
from evservo_app.race.plan import make_loop_factory


def measure(name: str, duration: float) -> dict:
    """Real-time factors of scenario ``name`` over ``duration`` simulated seconds: headless, then with
    the app's publishing (``headless_rtf``, ``app_rtf``, ``gui_updates_hz``, ``gui_busy_fraction``,
    ``payload_kib_per_update``, ``steps``)."""
    loop = ClosedLoop(load_scenario(name))
    for _ in range(25):
        loop.step()  # warm-up: numba caches, first renders
    loop.reset()
    n = int(round(duration / loop.dt_s))
    t0 = time.perf_counter()
    for _ in range(n):
        loop.step()
    out = {"headless_rtf": n * loop.dt_s / (time.perf_counter() - t0), "steps": n}
    loop.close()
    runner = SimRunner(make_loop_factory(), name, default_settings(name), realtime=False)
    stop, gui = threading.Event(), {"updates": 0, "bytes": 0, "busy_s": 0.0}

    def gui_thread():
        while not stop.is_set():
            t = time.perf_counter()
            pub = runner.published
            view = view_of(pub.snapshot, pub.window, pub.settings)
            for img, ext in (
                (render_events(view), ".png"),
                (render_clusters(view), ".png"),
                (render_rgb(view), ".jpg"),
            ):
                ok, buf = cv2.imencode(ext, np.ascontiguousarray(img[:, :, ::-1]))
                gui["bytes"] += len(buf)
            gui["updates"] += 1
            gui["busy_s"] += time.perf_counter() - t
            stop.wait(max(0.0, 0.04 - (time.perf_counter() - t)))

    th = threading.Thread(target=gui_thread, daemon=True)
    t0 = time.perf_counter()
    runner.start()
    th.start()
    while runner.steps_done < n:
        time.sleep(0.002)
    wall = time.perf_counter() - t0
    steps = runner.steps_done
    stop.set()
    runner.stop()
    th.join()
    out.update(
        app_rtf=steps * runner.dt_s / wall,
        gui_updates_hz=gui["updates"] / wall,
        gui_busy_fraction=gui["busy_s"] / wall,
        payload_kib_per_update=gui["bytes"] / 1024 / max(gui["updates"], 1),
    )
    return out


if __name__ == "__main__":
    print(json.dumps(measure(sys.argv[1], float(sys.argv[2]))))
