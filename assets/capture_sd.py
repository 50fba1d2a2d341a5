#!/usr/bin/env python3
"""Capture the default desired features s_d into assets/sd_default.json (as in the paper, §3.2).

    .venv/bin/python assets/capture_sd.py            # rewrites assets/sd_default.json
    .venv/bin/python assets/capture_sd.py --robot-top textured   # rewrites assets/sd_textured.json

The arm stays still in its home pose (stage 1 forced) while the mobile robot crosses under the
camera at SPEED_M_S, heading -90° (to the right of the event camera's image), the direction and
speed of the built-in sudden start. At the DVS packet where the robot's true centre is nearest
the DVS image centre, the AVF of that packet is the DVS s_d, the event tracker's four points the
tracker's, and the frame camera's features of an image rendered at that instant are the classical
s_d; the true centre in each image is the reference of the reported image error.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from evservo.control.desired import SD_PATHS, SOURCES, default_sd_path, sd_to_json  # noqa: E402
from evservo.loop import DVS, DVS_HOME_VIEW_XY_M, ClosedLoop, LoopSettings, Scenario  # noqa: E402
from evservo.pipeline.tracker_config import TrackerConfig  # noqa: E402
from evservo.world.paths import Accelerate, Cruise, RobotPath  # noqa: E402

SPEED_M_S = 0.3
START_OFFSET_M = 0.25  # start this far to the image's left of the centre (world +y)


def capture(robot_top: str = "two_tone") -> tuple[dict, dict]:
    x, y = DVS_HOME_VIEW_XY_M
    path = RobotPath(x, y + START_OFFSET_M, -90.0, (Accelerate(SPEED_M_S, 5.0), Cruise(distance_m=0.6)))
    settings = LoopSettings(forced_stage=1, pipeline=replace(LoopSettings().pipeline, tracker=TrackerConfig()))
    sc = Scenario("capture-sd", (path,), duration_s=2.0, seed=0, robot_top=robot_top, settings=settings)
    loop = ClosedLoop(sc, sd={})
    cx = loop.world.intrinsics(DVS)[0, 2]
    snap = loop.snapshot
    while snap.target_px[DVS][0] < cx:  # the robot crosses to the right: stop at the centre column
        if snap.sim_time_s >= sc.duration_s:
            raise SystemExit("capture failed: the robot never reached the image centre")
        snap = loop.step()
    sd = loop.capture_sd(fresh_frame=True)
    loop.close()
    meta = {
        "what": "desired features s_d per source (pixels: P1, P2, V1, V2) and the robot's true centre in each image",
        "captured_by": "assets/capture_sd.py",
        "robot_speed_m_s": SPEED_M_S,
        "heading_deg": -90.0,
        "robot_top": robot_top,
        "sim_time_s": snap.sim_time_s,
        "true_centre_dvs_px": snap.target_px[DVS].tolist(),
    }
    return sd, meta


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description="capture the default s_d of a robot top")
    ap.add_argument("--robot-top", default="two_tone", choices=sorted(SD_PATHS))
    top = ap.parse_args().robot_top
    sd, meta = capture(top)
    missing = set(SOURCES) - set(sd)
    if missing:
        raise SystemExit(f"capture failed: no features for {sorted(missing)}")
    out = default_sd_path(top)
    out.write_text(sd_to_json(sd, meta))
    print(f"wrote {out}")
    for name, d in sd.items():
        print(name, "points", np.round(d.points_px, 2).tolist(), "centre", np.round(d.target_centre_px, 2).tolist())
