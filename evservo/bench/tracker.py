"""Benchmark of the event tracker beside the event pipeline (``evservo bench tracker``).

On the same events in the same run, cut into ``packet_us`` packets (1 ms: the DVS128 drivers'
packet, see DESIGN.md): :class:`~evservo.pipeline.EventPipeline` on the raw packets (its own background-activity
filter, transitions, classes, histogram, clusters, AVF); the background-activity filter alone
(the pipeline's ``FilterConfig``); and :class:`~evservo.pipeline.EventTracker` on the filtered packets, reporting at
each packet end. Inputs: a synthetic scene at about ``rate_meps`` (two-tone objects crossing the
DVS128 plus 0.2 Hz/px background, :func:`evservo.bench.pipeline.synthetic_scene`; 2 Meps is
the DVS128's peak) and the real recording ``../shared/data/dvs128/DVS128-2017-03-21-short.aedat``
(skipped when absent). Figures are CPU time of the calling thread (the machine may be shared;
wall-clock percentiles beside them), after a warm-up that loads or compiles the numba kernels.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from ..events import DVS128, SensorSize, packets_by_time
from ..pipeline.config import PipelineConfig
from ..pipeline.filters import make_filter
from ..pipeline.tracker import EventTracker
from ..pipeline.tracker_config import TrackerConfig
from .pipeline import RECORDING, _timed, run_chain, synthetic_scene


def _filtered_packets(events: np.ndarray, packet_us: int, config: PipelineConfig):
    """(filtered packet, packet end µs) per packet, and the filter's timing on the raw packets."""
    packets = list(packets_by_time(events, packet_us))
    start = int(events["t"][0])
    ends = [start + (k + 1) * packet_us for k in range(len(packets))]
    make_filter(config.filter, config.sensor_size).process(packets[0])  # warm-up
    filt = make_filter(config.filter, config.sensor_size)
    kept = []
    timing = _timed(lambda p: kept.append(filt.process(p)), packets)
    return list(zip(kept, ends)), timing


def measure(
    events: np.ndarray,
    sensor_size: SensorSize = DVS128,
    packet_us: int = 1000,
    tracker_config: TrackerConfig | None = None,
    pipeline_config: PipelineConfig | None = None,
) -> dict:
    """Costs of the pipeline, the filter and the tracker on one stream; see the module docstring.

    Returns counts, per-event costs (ns CPU: the tracker's per filtered event and per raw event),
    per-packet CPU and wall latency p50/p99 (µs), and the ratio of the tracker's CPU time to the
    pipeline's.
    """
    pipeline_config = PipelineConfig(sensor_size=sensor_size) if pipeline_config is None else pipeline_config
    tracker_config = TrackerConfig() if tracker_config is None else tracker_config
    filtered, filter_timing = _filtered_packets(events, packet_us, pipeline_config)
    warm = EventTracker(tracker_config, sensor_size)
    for packet, end in filtered[:50]:
        warm.process(packet, end)
    tracker = EventTracker(tracker_config, sensor_size)
    tracker_timing = _timed(lambda item: tracker.process(*item), filtered)
    pipeline_timing = run_chain(events, packet_us, pipeline_config)
    n_raw = int(events.size)
    n_kept = int(sum(p.size for p, _ in filtered))
    duration_s = (int(events["t"][-1]) - int(events["t"][0])) * 1e-6
    return {
        "events": n_raw,
        "events_filtered": n_kept,
        "duration_s": duration_s,
        "packets": len(filtered),
        "rate_meps": n_raw / duration_s / 1e6,
        "tracker_ns_per_filtered_event": tracker_timing["cpu_s"] / max(n_kept, 1) * 1e9,
        "tracker_ns_per_event": tracker_timing["cpu_s"] / n_raw * 1e9,
        "filter_ns_per_event": filter_timing["cpu_s"] / n_raw * 1e9,
        "pipeline_ns_per_event": pipeline_timing["cpu_s"] / n_raw * 1e9,
        "tracker_packet_cpu_p50_us": tracker_timing["cpu_p50_us"],
        "tracker_packet_cpu_p99_us": tracker_timing["cpu_p99_us"],
        "tracker_packet_wall_p50_us": tracker_timing["p50_us"],
        "tracker_packet_wall_p99_us": tracker_timing["p99_us"],
        "pipeline_packet_cpu_p50_us": pipeline_timing["cpu_p50_us"],
        "pipeline_packet_cpu_p99_us": pipeline_timing["cpu_p99_us"],
        "tracker_over_pipeline": tracker_timing["cpu_s"] / pipeline_timing["cpu_s"],
        "filter_plus_tracker_over_pipeline": (filter_timing["cpu_s"] + tracker_timing["cpu_s"])
        / pipeline_timing["cpu_s"],
        "tracker_busy_fraction": tracker_timing["cpu_s"] / duration_s,
    }


def run_benchmark(seconds: float = 2.0, rate_meps: float = 2.0, seed: int = 0, packet_us: int = 1000) -> dict:
    """``{"synthetic": measure(...), "recording": measure(...) or None}`` (None when the file is absent)."""
    results = {"synthetic": measure(synthetic_scene(seconds, rate_meps, seed), DVS128, packet_us), "recording": None}
    if RECORDING.is_file():
        from ..io import open_events

        source = open_events(RECORDING)
        results["recording"] = measure(source.read(), source.sensor_size, packet_us)
    return results


def format_result(name: str, r: dict) -> str:
    """Two lines of text for one input."""
    return (
        f"{name}: {r['events']:,} events over {r['duration_s']:.2f} s ({r['rate_meps']:.2f} Meps), "
        f"{r['events_filtered']:,} after the background-activity filter, {r['packets']:,} packets\n"
        f"  tracker {r['tracker_ns_per_filtered_event']:.1f} ns per filtered event "
        f"({r['tracker_ns_per_event']:.1f} per raw event), packet CPU p50/p99 "
        f"{r['tracker_packet_cpu_p50_us']:.1f}/{r['tracker_packet_cpu_p99_us']:.1f} µs "
        f"(wall {r['tracker_packet_wall_p50_us']:.1f}/{r['tracker_packet_wall_p99_us']:.1f}), "
        f"busy {100 * r['tracker_busy_fraction']:.1f} % of real time\n"
        f"  pipeline {r['pipeline_ns_per_event']:.1f} ns per raw event, packet CPU p50/p99 "
        f"{r['pipeline_packet_cpu_p50_us']:.1f}/{r['pipeline_packet_cpu_p99_us']:.1f} µs; filter alone "
        f"{r['filter_ns_per_event']:.1f} ns per raw event\n"
        f"  tracker / pipeline {r['tracker_over_pipeline']:.3f}, (filter + tracker) / pipeline "
        f"{r['filter_plus_tracker_over_pipeline']:.3f}"
    )


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seconds", type=float, default=2.0, help="synthetic stream length (s)")
    parser.add_argument("--rate-meps", type=float, default=2.0, help="synthetic event rate (Meps)")
    parser.add_argument("--packet-us", type=int, default=1000, help="packet length (µs)")
    parser.add_argument("--seed", type=int, default=0)


def run(args: argparse.Namespace) -> None:
    t0 = time.perf_counter()
    results = run_benchmark(args.seconds, args.rate_meps, args.seed, args.packet_us)
    print(format_result("synthetic", results["synthetic"]))
    if results["recording"] is None:
        print(f"real recording: skipped, {RECORDING} not found")
    else:
        print(format_result(f"real DVS128 ({RECORDING.name})", results["recording"]))
    print(f"(total {time.perf_counter() - t0:.1f} s)")
