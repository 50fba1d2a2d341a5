"""``evservo stream`` and ``evservo live``: a recording served as DV's network output; the pipeline on a live source.

    evservo stream FILE --port N [--host H] [--loop] [--speed X] [--wait-client S]
    evservo live (--stream HOST:PORT | --camera [SERIAL]) --duration S [--record FILE.aedat4] [--out DIR]
                 [--tau1 US --tau2 US --eps US --r PX --filter KIND ... as `evservo replay`] [--reconnects N]

``stream`` serves any file ``evservo replay`` reads, stamped on the wall clock at its own pace × X
(:mod:`evservo.io.serve`), until it ends (or Ctrl-C with ``--loop``). ``live`` reads the source in a child
process (:mod:`evservo.io.live`), cuts it into packets on the sensor's clock and runs replay's own code path
over them (:func:`evservo.runs.replay.replay_source`): the same DIR/summary.json and PNGs, with the source's
counters under ``live``; a progress line on stderr gives the event rate and lag. Bad input, a refused
connection or no camera: one line ``evservo live: error: ...`` and exit code 2 (by :func:`evservo.cli.main.main`).
Importing this module is cheap.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from .replay import add_pipeline_flags

PROGRESS_EVERY_S = 1.0
"""Seconds between progress lines of ``evservo live``."""


def add_live_parsers(subparsers) -> None:
    """Register ``stream`` and ``live`` on an ``add_subparsers()`` object."""
    s = subparsers.add_parser(
        "stream",
        help="serve a recording as DV's network output (dv.io.NetworkWriter), at its own pace",
        description="Serve an event file (any format `evservo replay` reads) on HOST:PORT as DV's network TCP "
        "output does, stamped on the wall clock at the recording's own pace × --speed; the clock starts when the "
        "first client connects. Try the live path without a camera: `evservo live --stream HOST:PORT`.",
    )
    s.add_argument("file", type=Path, help="event file; the format is recognised by content")
    s.add_argument("--port", type=int, required=True, help="TCP port to listen on (1..65535)")
    s.add_argument("--host", default="127.0.0.1", help="address to listen on (default 127.0.0.1)")
    s.add_argument("--loop", action="store_true", help="start again at the end, until Ctrl-C")
    s.add_argument("--speed", type=float, default=1.0, metavar="X", help="× the recording's pace (default 1)")
    s.add_argument(
        "--wait-client", type=float, default=60.0, metavar="S", help="seconds to wait for a first client (default 60)"
    )
    lv = subparsers.add_parser(
        "live",
        help="run the pipeline on a DV network stream or an event camera; summary and PNGs as replay",
        description="Read a DV network stream (--stream HOST:PORT, e.g. from `evservo stream` or DV's network "
        "output) or a USB event camera (--camera [SERIAL]) for --duration seconds, run the event pipeline on it in "
        "1 ms packets at the sensor's own size, and write DIR/summary.json and the PNGs of `evservo replay`.",
    )
    src = lv.add_mutually_exclusive_group(required=True)
    src.add_argument("--stream", metavar="HOST:PORT", help="a DV network stream (DV's 'Network TCP server' output)")
    src.add_argument(
        "--camera", nargs="?", const="", metavar="SERIAL", help="a USB camera by serial number, or the first found"
    )
    lv.add_argument("--duration", type=float, required=True, metavar="S", help="seconds to listen (wall clock)")
    lv.add_argument("--record", type=Path, metavar="FILE", help="also write every event received (.aedat4 or .npz)")
    lv.add_argument(
        "--reconnects",
        type=int,
        metavar="N",
        help="failed reconnections in a row after which to stop (default: keep trying until --duration)",
    )
    lv.add_argument(
        "--quiet-s", type=float, default=2.0, metavar="S", help="seconds without events that count as a gap (2)"
    )
    add_pipeline_flags(lv)
    lv.add_argument("--out", type=Path, metavar="DIR", help="output directory (default runs/live)")
    lv.add_argument("--no-plots", action="store_true", help="write only summary.json")
    lv.add_argument("--no-progress", action="store_true", help="no progress line")


def main_stream(args) -> int:
    """``evservo stream``: 0 once the recording was served; bad input raises ``ValueError`` (exit 2)."""
    from ..io.serve import serve_in_child
    from ..runs.replay import _open

    if not 0 < args.port < 65536:
        raise ValueError(f"--port must be in 1..65535, got {args.port}")
    if not 0 < args.speed < float("inf"):
        raise ValueError(f"--speed must be a number > 0 (× the recording's own pace), got {args.speed}")
    if not 0 < args.wait_client < float("inf"):
        raise ValueError(f"--wait-client must be a number of seconds > 0, got {args.wait_client}")
    if not args.file.is_file():
        missing = not args.file.exists()
        raise ValueError(f"event file {args.file} does not exist" if missing else f"{args.file} is not a file")
    import numpy as np

    src = _open(args.file)
    parts = list(src.chunks())
    events = np.concatenate(parts) if parts else np.zeros(0)
    size = src.sensor_size

    def ready() -> None:
        print(
            f"streaming {args.file.name} ({events.size:,} events, {size.width}×{size.height}) on "
            f"{args.host}:{args.port} at × {args.speed:g}; waiting for a client",
            flush=True,
        )

    start = time.perf_counter()
    c = serve_in_child(
        events, size, args.port, args.host, ready, speed=args.speed, loop=args.loop, wait_client_s=args.wait_client
    )
    wall = time.perf_counter() - start
    print(
        f"sent {c.events:,} events in {c.batches:,} batches ({c.loops} loops, {c.late_batches} late) in {wall:.1f} s",
        flush=True,
    )
    return 0


def _progress(source, t_start: float):
    """A function printing the live progress line (event rate, lag) at most every :data:`PROGRESS_EVERY_S`."""
    state = {"t": t_start, "events": 0}

    def show(force: bool = False) -> None:
        now = time.monotonic()
        if not force and now - state["t"] < PROGRESS_EVERY_S:
            return
        c = source.counters
        rate = (c.events - state["events"]) / max(now - state["t"], 1e-9)
        p50, p99 = c.lag_quantile_us(0.5), c.lag_quantile_us(0.99)
        lag = "lag -" if p50 is None else f"lag p50 {p50 / 1000:.1f} ms p99 {p99 / 1000:.1f} ms"
        print(
            f"{source.config.name} [{source.status}] {c.events:,} events, {rate:,.0f} ev/s, {lag}, gaps {c.gaps}",
            file=sys.stderr,
            flush=True,
        )
        state.update(t=now, events=c.events)

    return show


def _ms(value) -> str:
    return "-" if value is None else f"{value:.3g} ms"


def _warm_up(cfg) -> None:
    """Run a few events through a small copy of the pipeline, so its first live packet is not a compile."""
    from dataclasses import replace

    from ..events import SensorSize, make_events
    from ..pipeline import EventPipeline

    size = SensorSize(16, 16)
    pipe = EventPipeline(replace(cfg, sensor_size=size))
    n = 64
    ev = make_events(
        [100 * i for i in range(n)],
        [i % 16 for i in range(n)],
        [i // 4 % 16 for i in range(n)],
        [i % 2 for i in range(n)],
        size,
    )
    res = pipe.process(ev, 100 * n)
    pipe.flush(res.t_us)


def main_live(args) -> int:
    """``evservo live``: 0 when the live windows were written; bad input, a refused connection or no camera
    raise ``ValueError`` (exit 2)."""
    from ..io.atomic import earlier_outputs
    from ..io.live import LiveConfig, LiveSource, parse_address
    from ..io.open import write_events
    from ..runs.replay import (
        REPLAY_OUTPUT_BYTES,
        REPLAY_OUTPUTS,
        ChunkSource,
        ReplayConfig,
        replay_source,
        summary_dict,
        write_replay,
    )
    from .replay import _stop_checked, pipeline_config_from_args
    from .safety import check_outputs, save_or_fallback

    if not 0 < args.duration < float("inf"):
        raise ValueError(f"--duration must be a number of seconds > 0, got {args.duration}")
    if not 0 < args.quiet_s < float("inf"):
        raise ValueError(f"--quiet-s must be a number of seconds > 0 (a gap: no events that long), got {args.quiet_s}")
    cfg = pipeline_config_from_args(args)
    rc = ReplayConfig(packet_us=args.packet_us, window_us=args.window_us, image_windows=args.images)
    live_cfg = LiveConfig(
        stream=None if args.stream is None else parse_address(args.stream),
        camera=args.camera or "",
        quiet_s=args.quiet_s,
        max_reconnects=args.reconnects,
    )
    out = args.out or Path("runs") / "live"
    need = REPLAY_OUTPUT_BYTES if not args.no_plots else 100_000
    check_outputs(out, args.record, need, earlier_outputs(REPLAY_OUTPUTS))  # before listening, not after
    _warm_up(cfg)  # compile the pipeline's kernels before events queue up behind it
    recorded = []
    with LiveSource(live_cfg) as source:
        size = source.connect()
        show = _progress(source, time.monotonic()) if not args.no_progress else (lambda force=False: None)

        def chunks():
            for ev in source.chunks(args.duration):
                if args.record is not None:
                    recorded.append(ev)
                show()
                yield ev

        fmt = "dv-network" if live_cfg.stream is not None else "camera"
        live_chunks = _stop_checked(ChunkSource(live_cfg.name, fmt, size, None, chunks))  # as evservo replay
        result = replay_source(live_chunks, cfg, rc, progress=False)
        show(force=True)
    result.extra["live"] = {"source": live_cfg.name, "camera_name": source.camera_name, **source.counters.as_dict()}
    written = save_or_fallback(lambda dest: write_replay(result, dest, plots=not args.no_plots), out)
    if args.record is not None:
        import numpy as np

        written.append(write_events(args.record, np.concatenate(recorded), size))
    s = summary_dict(result)
    t = s["transitions"]
    live = s["live"]
    print(
        f"{live_cfg.name} ({size.width}×{size.height}): {s['events_read']:,} events received in "
        f"{live['batches']:,} batches, {live['gaps']} gaps, "
        f"lag p50 {_ms(live['lag_p50_ms'])} p99 {_ms(live['lag_p99_ms'])} (arrival p50 "
        f"{_ms(live['arrival_lag_p50_ms'])} p99 {_ms(live['arrival_lag_p99_ms'])}); "
        f"transitions fast/band/slow {t['fast']:,}/{t['band']:,}/{t['slow']:,}, band clusters in "
        f"{s['windows_with_band_clusters']}/{s['n_windows']} windows, AVF in {s['windows_with_avf']}"
        + (f", tracked in {s['windows_with_track']}" if s["tracker_run"] else "")
    )
    print("wrote " + ", ".join(str(p) for p in written))
    return 0
