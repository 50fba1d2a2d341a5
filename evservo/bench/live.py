"""The live path over loopback: ``evservo bench live [--speeds 5,20]``.

For each speed X, serves (converted whole before its clock starts, so that any rate can be offered) the real
DVS128 recording ``../shared/data/dvs128/DVS128-2017-03-21-short.aedat``
(skipped with a message when absent) as ``evservo stream --speed X`` does (:func:`evservo.io.serve.serve_in_child`,
a child process), reads it with :class:`evservo.io.live.LiveSource` (another child) and runs the pipeline over it
with replay's code (:func:`evservo.runs.replay.replay_source`). Prints the offered rate (events over the
recording's span / X), the events received, the writer's late batches, and the lag p50/p99 from an event's stamp
to its delivery to the pipeline and to its arrival in the process (ms), with the load average. Figures are
printed, never asserted.
"""

from __future__ import annotations

import argparse
import os
import socket
import threading
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
RECORDING = ROOT.parent / "shared" / "data" / "dvs128" / "DVS128-2017-03-21-short.aedat"


def _speeds(text: str) -> list[float]:
    values = [float(v) for v in text.split(",") if v.strip()]
    if not values or any(v <= 0 for v in values):
        raise argparse.ArgumentTypeError(f"--speeds must be comma-separated numbers > 0, got {text!r}")
    return values


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--recording", type=Path, default=RECORDING, help="an event file (any replay format)")
    parser.add_argument("--speeds", type=_speeds, default=[5.0, 20.0], help="comma-separated × pace (5,20)")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def measure_live(recording: Path, speed: float) -> dict:
    """One stream → live run at ``speed``; its figures (rates in events/s, lags in ms)."""
    import numpy as np

    from ..io.live import LiveConfig, LiveSource
    from ..io.serve import _build_time_s, serve_in_child
    from ..pipeline import PipelineConfig
    from ..runs.replay import ChunkSource, _open, replay_source

    src = _open(recording)
    events = np.concatenate(list(src.chunks()))
    port = _free_port()
    ready, served = threading.Event(), {}

    def serve() -> None:
        served["c"] = serve_in_child(events, src.sensor_size, port, on_ready=ready.set, speed=speed, prebuild_s=1e9)

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    ready.wait(60)
    build_s = _build_time_s(events)  # the stream's clock waits for its whole pass to be converted: no gap then
    # quiet: the conversion may be tried three times, each twice the last (evservo.io.serve.PREBUILD_TRIES)
    cfg = LiveConfig(stream=("127.0.0.1", port), quiet_s=5.0 + 6 * build_s, max_reconnects=0)
    with LiveSource(cfg) as live:
        size = live.connect()
        replay_source(ChunkSource(cfg.name, "dv-network", size, None, lambda: live.chunks(120)), PipelineConfig(),
                      progress=False)  # fmt: skip
    thread.join(60)
    c = live.counters
    span_s = (int(events["t"][-1]) - int(events["t"][0])) / 1e6
    return {
        "speed": speed,
        "offered_eps": events.size / (span_s / speed),
        "sent": served.get("c").events if "c" in served else None,
        "late_batches": served.get("c").late_batches if "c" in served else None,
        "received": c.events,
        "gaps": c.gaps,
        "connects": c.connects,
        "lag_ms": (c.lag_quantile_us(0.5) / 1000, c.lag_quantile_us(0.99) / 1000),
        "arrival_lag_ms": (c.lag_quantile_us(0.5, True) / 1000, c.lag_quantile_us(0.99, True) / 1000),
    }


def run(args: argparse.Namespace) -> None:
    if not args.recording.is_file():
        print(f"live: skipped, {args.recording} is absent")
        return
    for speed in args.speeds:
        r = measure_live(args.recording, speed)
        load = os.getloadavg()[0]
        print(
            f"live × {speed:g}: offered {r['offered_eps'] / 1e6:.3f} Meps, {r['received']:,}/{r['sent']:,} events "
            f"received ({r['connects']} connections), {r['late_batches']} late writer batches; lag to the pipeline "
            f"p50 {r['lag_ms'][0]:.3g} ms p99 {r['lag_ms'][1]:.3g} ms, to the process p50 "
            f"{r['arrival_lag_ms'][0]:.3g} ms p99 {r['arrival_lag_ms'][1]:.3g} ms "
            f"(load average {load:.1f} on {os.cpu_count()} cores)"
        )
