"""A minimal browser viewer over the closed loop, in the app's pattern: the loop steps in this
thread, the GUI callbacks only hand new settings to the loop (it applies them at its next step),
and the page shows the DVS events of the last 40 ms and the stage.

    .venv/bin/python examples/minimal_viewer.py [--scenario sudden-start] [--port 8081]
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace

import numpy as np
import viser

import evservo


def event_image(packets: list, scale: int = 3) -> np.ndarray:
    """The events of ``packets`` (pipeline results): ON orange, OFF blue on black, the sensor's pixels
    scaled up ``scale`` times (RGB uint8)."""
    img = np.zeros((128, 128, 3), np.uint8)
    for result in packets:
        ev = result.events
        img[ev["y"], ev["x"]] = np.where(ev["p"][:, None] == 1, (255, 110, 60), (70, 160, 255))
    return img.repeat(scale, axis=0).repeat(scale, axis=1)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="sudden-start", help="a built-in name or a .toml file")
    ap.add_argument("--port", type=int, default=8081)
    ap.add_argument("--steps", type=int, default=None, help="stop after this many steps (default: run on)")
    args = ap.parse_args(argv)

    loop = evservo.ClosedLoop(evservo.load_scenario(args.scenario))
    server = viser.ViserServer(host="127.0.0.1", port=args.port, verbose=False)
    print(f"open http://127.0.0.1:{server.get_port()}")
    status = server.gui.add_markdown("starting …")
    image = server.gui.add_image(event_image([]), label="DVS events")
    gain = server.gui.add_slider("λ on the AVF (1/s)", 1.0, 150.0, 1.0, loop.settings.lambda_per_s)

    @gain.on_update
    def _(_event) -> None:  # no numerics here: the loop takes the new settings at its next step
        loop.apply(replace(loop.settings, lambda_per_s=float(gain.value)))

    steps, shown, packets = 0, 0.0, []
    while args.steps is None or steps < args.steps:
        snap = loop.step()
        steps += 1
        packets.append(snap.pipeline_result)
        if snap.sim_time_s >= loop.scenario.duration_s:
            snap, packets = loop.reset(), []
        if time.perf_counter() - shown > 0.04:  # the GUI at 25 Hz, with the packets since its last update
            image.image = event_image(packets)
            packets = []
            status.content = f"t = {snap.sim_time_s:.2f} s · stage {snap.stage} · error {snap.error_px:.1f} px"
            shown = time.perf_counter()
    loop.close()
    server.stop()
    return steps


if __name__ == "__main__":
    main()
