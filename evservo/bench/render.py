"""Benchmark: the fast renderer against the TinyRenderer, both hand cameras, the closed loop's view.

    evservo bench render [--frames N]

The typical view of the closed loop: the arm at its home pose (both cameras 0.6 m above the
table), the grey surround under the table, one mobile robot with the textured top driving under
the cameras (1 mm per frame along its heading, turning 0.2° per frame), so that every frame is a
new scene. Each figure is the median wall time of ``World.render_intensity`` (128 × 128 DVS,
float grey) or ``World.render`` (320 × 240 frame camera, RGB uint8) over the frames: everything
included (pose queries, camera pose, the luma conversion for the TinyRenderer's grey). The first
frames (numba compilation, caches) are not counted. Timings, never asserted in a test.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time
from dataclasses import dataclass

from ..world import assets
from ..world.sim import World, WorldConfig
from ..world.surround import add_table_surround

START_XY_M = (0.58, -0.03)
"""Where the robot starts (world, m): 7 cm behind the DVS's view centre (0.65, −0.03), heading +x."""
STEP_M, TURN_RAD = 1e-3, math.radians(0.2)
WARMUP_FRAMES = 5


@dataclass(frozen=True)
class Timing:
    """Median and 90th percentile wall time (ms) per frame of one renderer on one camera."""

    renderer: str
    camera: str
    median_ms: float
    p90_ms: float


def measure(renderer: str, frames: int = 300) -> list[Timing]:
    """Time ``frames`` renders of each camera with ``renderer`` (``"fast"`` or ``"pybullet"``)."""
    if not isinstance(frames, int) or frames < 10:
        raise ValueError(f"frames must be an integer >= 10, got {frames!r}")

    out = []
    with World(WorldConfig(robot_top="textured", robot_poses=((*START_XY_M, 0.0),), renderer=renderer)) as world:
        add_table_surround(world)
        for camera, call in ((assets.DVS_FRAME, world.render_intensity), (assets.RGB_FRAME, world.render)):
            times = []
            for k in range(frames + WARMUP_FRAMES):
                yaw = TURN_RAD * (k % 200)
                x = START_XY_M[0] + STEP_M * (k % 200)
                world.set_robot_pose(0, x, START_XY_M[1] + 0.02 * math.sin(yaw), yaw)
                t0 = time.perf_counter()
                call(camera)
                times.append(time.perf_counter() - t0)
            times = sorted(times[WARMUP_FRAMES:])
            out.append(Timing(renderer, camera, 1e3 * statistics.median(times), 1e3 * times[int(0.9 * len(times))]))
    return out


def report(frames: int = 300) -> str:
    """One table: ms per frame (median, p90) of both renderers on both cameras, and the speed-up."""
    fast, tiny = measure("fast", frames), measure("pybullet", frames)
    lines = [f"{'camera':<34} {'fast ms (p90)':>16} {'TinyRenderer ms (p90)':>24} {'speed-up':>9}"]
    names = {assets.DVS_FRAME: "DVS 128x128 grey (render_intensity)", assets.RGB_FRAME: "RGB 320x240 colour (render)"}
    for f, t in zip(fast, tiny):
        lines.append(
            f"{names[f.camera]:<34} {f.median_ms:8.3f} ({f.p90_ms:5.3f}) {t.median_ms:14.2f} ({t.p90_ms:6.2f})"
            f" {t.median_ms / f.median_ms:8.1f}x"
        )
    return "\n".join(lines)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--frames", type=int, default=300, help="frames timed per camera and renderer (default 300)")


def run(args: argparse.Namespace) -> None:
    print(report(args.frames))
